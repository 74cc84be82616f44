"""routing bench episode (sim/episode_bench.py) and the profiler it reads (routing/profiling.py)."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from routing import profiling
from routing.cli import main

TREE = Path(__file__).resolve().parents[2] / "trees" / "cable_routing.yaml"


def test_profiler_sections_are_exclusive_and_windowed():
    p = profiling.Profiler()
    with profiling.use(p):
        with profiling.section("tree"):  # before start(): not recorded
            time.sleep(0.002)
        p.start()
        with profiling.section("tree"):
            time.sleep(0.01)
            with profiling.section("ik"):
                time.sleep(0.02)
        p.stop()
        with profiling.section("ik"):  # after stop(): not recorded
            time.sleep(0.002)
    assert profiling.active() is not p  # use() restores the default
    split = p.split_s()
    assert split["ik"] >= 0.02 and p.calls == {"tree": 1, "ik": 1}
    # the parent's time excludes the nested section's
    assert 0.01 <= split["tree"] < 0.02
    assert sum(split.values()) <= p.window_s
    assert set(profiling.SECTIONS) <= set(split)


def test_default_profiler_records_nothing():
    assert profiling.active().enabled is False
    with profiling.section("physics"):
        pass
    assert not hasattr(profiling.active(), "exclusive_s")


def test_bench_episode_json(capsys):
    code = main(["bench", "episode", str(TREE), "--max-time", "1", "--json"])
    out = capsys.readouterr().out
    assert code == 0
    res = json.loads(out)
    for key in ("sim_s", "wall_s", "physics_only_wall_s", "overhead_ratio", "split_s"):
        assert key in res
    split = res["split_s"]
    assert set(profiling.SECTIONS) <= set(split)
    assert all(v >= 0 for v in split.values())
    assert sum(split.values()) <= res["wall_s"] * (1 + 1e-9)
    assert res["physics_only_wall_s"] > 0
    assert res["overhead_ratio"] == pytest.approx(res["wall_s"] / res["physics_only_wall_s"])
    assert res["sim_s"] == pytest.approx(1.0, abs=0.02)
    # the bare physics covers the same sim time with as many mj_step calls as the episode
    assert res["physics_only_sim_s"] == pytest.approx(res["sim_s"], abs=1e-6)
    assert res["calls"]["physics"] == res["physics_steps"] > 0
    assert split["physics"] > 0 and split["ik"] > 0 and 0 < res["calls"]["ik"] <= res["ticks"]


def test_bench_episode_behaves_as_routing_run(tmp_path, capsys):
    """The profiled episode is the same episode: same status and metrics as routing run."""
    assert main(["bench", "episode", str(TREE), "--max-time", "1", "--json", "--seed", "3"]) == 0
    res = json.loads(capsys.readouterr().out)
    main(["run", str(TREE), "--max-time", "1", "--seed", "3", "--out", str(tmp_path / "r"),
          "--quiet"])
    capsys.readouterr()
    run = json.loads((tmp_path / "r" / "result.json").read_text())
    assert res["status"] == run["status"] and res["metrics"] == run["metrics"]


def test_bench_episode_bad_input(capsys):
    assert main(["bench", "episode", str(TREE), "--max-time", "-1"]) == 2
    assert "--max-time" in capsys.readouterr().err
    assert main(["bench", "episode", "no/such/tree.yaml"]) == 2
