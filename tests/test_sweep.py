"""routing.sweep: the local and Ray engines, resume, crashing and hanging episodes, summaries,
and a sweep episode reproduced by `routing run --seed N` on the simulation."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from routing import sweep
from routing.tree.loader import load_tree

DATA = Path(__file__).resolve().parent / "tree" / "data"
FAKE = {"fake": "routing.tree.testing:create_fake"}


@pytest.fixture
def fake_env(monkeypatch):
    """Workers register the testing skills (ROUTING_TEST_SKILLS=1 is passed to them)."""
    monkeypatch.setenv("ROUTING_TEST_SKILLS", "1")
    from routing.tree import testing

    testing.register_testing_skills()


def _tree(tmp_path: Path, mode: str, above: float) -> Path:
    text = (DATA / "sweep_fake.yaml").read_text(encoding="utf-8")
    p = tmp_path / f"sweep_{mode}.yaml"
    p.write_text(text.replace("ABOVE", str(above)).replace("MODE", mode), encoding="utf-8")
    return p


def _x(tree: Path, seed: int) -> float:
    return load_tree(tree, seed=seed).randomized["factors"]["data.constants.x"]


def _sweep(tree, n, out, **kw):
    kw.setdefault("backend", "fake")
    kw.setdefault("backend_factories", FAKE)
    kw.setdefault("quiet", True)
    return sweep.run_sweep(tree, n, out, **kw)


def test_wilson_interval():
    lo, hi = sweep.wilson95(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert sweep.wilson95(0, 5)[0] == 0.0 and sweep.wilson95(5, 5)[1] == 1.0
    # exactly 0 / 1 at the ends for every n (rounding gave 5.6e-17 at n = 3, and the summary
    # plot's error bars then failed with "'yerr' must not contain negative values")
    for n in range(1, 300):
        assert sweep.wilson95(0, n)[0] == 0.0 and sweep.wilson95(n, n)[1] == 1.0


def test_sweep_outcomes_follow_the_sampled_factors_and_resume(tmp_path, fake_env, monkeypatch):
    tree = _tree(tmp_path, "fail", 0.5)
    out = tmp_path / "out"
    s = _sweep(tree, 6, out, workers=2)
    expect = {seed: _x(tree, seed) <= 0.5 for seed in range(6)}
    assert 0 < sum(expect.values()) < 6  # both outcomes occur in these seeds
    for seed, ok in expect.items():
        r = json.loads((out / "episodes" / str(seed) / "result.json").read_text())
        assert r["success"] is ok and r["seed"] == seed
        assert r["randomized"]["factors"]["data.constants.x"] == pytest.approx(_x(tree, seed))
        assert (out / "episodes" / str(seed) / "ticks.jsonl").stat().st_size > 0
    assert s["episodes"] == 6 and s["successes"] == sum(expect.values())
    assert s["wilson95"] == list(sweep.wilson95(s["successes"], 6))
    assert {f["seed"] for f in s["failures"]} == {k for k, v in expect.items() if not v}
    assert all(f["node"] == "/main/Misbehave" for f in s["failures"])
    assert sum(c["episodes"] for k, c in s["by"].items() if k.startswith("cable.preset=")) == 6
    for name in ("summary.json", "summary.md", "summary.png"):
        assert (out / name).stat().st_size > 0
    # resume: nothing runs again (no engine is even started), same summary
    mtimes = {p: p.stat().st_mtime_ns for p in out.glob("episodes/*/result.json")}

    def no_engine(*a, **k):
        raise AssertionError("an engine was started although every episode has a result")

    monkeypatch.setattr(sweep, "_run_local", no_engine)
    s2 = _sweep(tree, 6, out, workers=2)
    assert s2["successes"] == s["successes"] and s2["failures"] == s["failures"]
    assert mtimes == {p: p.stat().st_mtime_ns for p in out.glob("episodes/*/result.json")}
    # one more episode: only that one runs
    monkeypatch.undo()
    monkeypatch.setenv("ROUTING_TEST_SKILLS", "1")
    ran = []
    real = sweep._run_local

    def spy(tasks, *a, **k):
        ran.extend(t.key for t in tasks)
        return real(tasks, *a, **k)

    monkeypatch.setattr(sweep, "_run_local", spy)
    s3 = _sweep(tree, 7, out, workers=2)
    assert ran == ["6"] and s3["episodes"] == 7


def test_crashing_episode_is_recorded_and_the_sweep_goes_on(tmp_path, fake_env):
    tree = _tree(tmp_path, "exit", 0.5)
    out = tmp_path / "out"
    s = _sweep(tree, 5, out, workers=2)
    crash = {seed for seed in range(5) if _x(tree, seed) > 0.5}
    assert crash and len(crash) < 5
    for seed in range(5):
        r = json.loads((out / "episodes" / str(seed) / "result.json").read_text())
        if seed in crash:
            assert r["status"] == "ERROR" and "exit code 13" in r["reason"]
        else:
            assert r["status"] == "SUCCESS" and r["success"]
    assert s["successes"] == 5 - len(crash)


def test_raising_episode_is_an_error_result(tmp_path, fake_env):
    tree = _tree(tmp_path, "raise", 0.5)
    out = tmp_path / "out"
    _sweep(tree, 3, out, workers=1)
    for seed in range(3):
        r = json.loads((out / "episodes" / str(seed) / "result.json").read_text())
        assert r["success"] is (_x(tree, seed) <= 0.5)
        if not r["success"]:
            assert r["status"] == "ERROR" and "RuntimeError" in r["reason"]


def test_hanging_episode_hits_the_wall_limit(tmp_path, fake_env):
    tree = _tree(tmp_path, "hang", 0.6)
    out = tmp_path / "out"
    s = _sweep(tree, 4, out, workers=2, wall_limit_s=8.0)
    hang = {seed for seed in range(4) if _x(tree, seed) > 0.6}
    assert hang and len(hang) < 4
    for seed in range(4):
        r = json.loads((out / "episodes" / str(seed) / "result.json").read_text())
        assert (r["status"] == "HUNG") is (seed in hang)
        if seed in hang:
            assert "wall limit of 8 s" in r["reason"] and r["task_wall_s"] >= 8.0
    assert s["statuses"].get("HUNG") == len(hang)


def test_ray_engine_gives_the_same_results(tmp_path, fake_env):
    ray = pytest.importorskip("ray", reason="Ray is not installed (pip install '.[ray]')")
    tree = _tree(tmp_path, "fail", 0.5)
    local = _sweep(tree, 4, tmp_path / "local", workers=2)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"ROUTING_TEST_SKILLS": "1"}})
    try:
        remote = _sweep(tree, 4, tmp_path / "ray", workers=2, engine="ray")
    finally:
        ray.shutdown()
    assert remote["failures"] == local["failures"] and remote["by"] == local["by"]
    for seed in range(4):
        a = json.loads((tmp_path / "local" / "episodes" / str(seed) / "result.json").read_text())
        b = json.loads((tmp_path / "ray" / "episodes" / str(seed) / "result.json").read_text())
        for k in ("status", "success", "reason", "randomized", "metrics", "ticks"):
            assert a[k] == b[k], k


def test_bad_sweep_options(tmp_path):
    from routing.errors import ConfigError

    tree = DATA / "run_ok.yaml"
    with pytest.raises(ConfigError, match="--engine"):
        sweep.run_tasks([], engine="dask")
    with pytest.raises(ConfigError, match="--tactile"):
        sweep.run_sweep(tree, 2, tmp_path, tactile="maybe")
    with pytest.raises(ConfigError, match="--episodes"):
        sweep.run_sweep(tree, 0, tmp_path)


SIM_TREE = """\
name: sim_rnd
scene:
  cable: {preset: usb, length_m: 0.6}
randomize:
  cable.preset: {choice: [usb, rope]}
  clamp.position_m: {offset: [-2 cm, 2 cm]}
  sensor.noise_scale: {uniform: [0.5, 1.5]}
run: {max_time_s: 0.5}
tree:
  skill: MoveHand
  params: {q_rad: 0.3, duration_s: 2.0}
"""


def test_routing_run_reproduces_a_sim_sweep_episode(tmp_path, fake_env):
    """Episode 1 of a sweep on the MuJoCo backend == `routing run --seed 1` (same metrics)."""
    pytest.importorskip("mujoco")
    from routing.cli import main

    tree = tmp_path / "sim_rnd.yaml"
    tree.write_text(SIM_TREE, encoding="utf-8")
    out = tmp_path / "sweep"
    sweep.run_sweep(tree, 2, out, backend="sim", quiet=True, workers=1)
    assert main(["run", str(tree), "--seed", "1", "--out", str(tmp_path / "run1")]) in (0, 1)
    a = json.loads((out / "episodes" / "1" / "result.json").read_text())
    b = json.loads((tmp_path / "run1" / "result.json").read_text())
    assert a["randomized"] == b["randomized"]
    assert a["metrics"]["cable_preset"] == a["randomized"]["factors"]["cable.preset"]
    assert a["metrics"] == b["metrics"] and a["ticks"] == b["ticks"]
    e0 = json.loads((out / "episodes" / "0" / "result.json").read_text())
    assert e0["randomized"]["factors"] != a["randomized"]["factors"]


def test_sweep_cli_reports_bad_randomize_with_position(tmp_path, capsys):
    from routing.cli import main

    tree = tmp_path / "bad.yaml"
    tree.write_text("randomize:\n  cable.preset: {choice: [usb, rope], p: [0.7, 0.7]}\n"
                    "tree: {skill: Counter}\n", encoding="utf-8")
    assert main(["sweep", str(tree), "--episodes", "2", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert f"{tree}:2:42: randomize.cable.preset: probabilities sum to 1.4" in err
    assert not (tmp_path / "o").exists()  # nothing ran


def test_interrupt_keeps_finished_episodes_and_writes_their_summary(tmp_path, fake_env,
                                                                    monkeypatch):
    tree = _tree(tmp_path, "fail", 0.5)
    out = tmp_path / "out"
    calls = []
    real = sweep.Progress.__call__

    def ctrl_c_after_two(self, task, result):
        real(self, task, result)
        calls.append(task.key)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep.Progress, "__call__", ctrl_c_after_two)
    with pytest.raises(sweep.SweepInterrupted) as exc:
        _sweep(tree, 6, out, workers=1)
    assert sorted(exc.value.results) == sorted(calls)
    s = json.loads((out / "summary.json").read_text())
    assert s["interrupted"] is True and s["episodes"] == 2
    monkeypatch.undo()
    monkeypatch.setenv("ROUTING_TEST_SKILLS", "1")
    s2 = _sweep(tree, 6, out, workers=2)
    assert s2["episodes"] == 6 and "interrupted" not in s2


def test_sweep_and_randomize_do_not_import_sim_or_skills():
    """Layering: routing/ names no backend; only routing/cli.py names sim/ and skills/."""
    import ast

    root = Path(__file__).resolve().parents[1]
    for rel in ("routing/sweep.py", "routing/tree/randomize.py"):
        tree = ast.parse((root / rel).read_text(encoding="utf-8"))
        names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
        names += [n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
        bad = [m for m in names if m.split(".")[0] in ("sim", "skills", "mujoco")]
        assert not bad, (rel, bad)
