"""`routing run` end to end on the fake backend: result.json, ticks.jsonl, errors, safety."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from routing.cli import main
from routing.tree import testing as tt


def _run(args, capsys):
    code = main(["run", *args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def _read(out_dir):
    result = json.loads((out_dir / "result.json").read_text())
    ticks = [json.loads(line) for line in (out_dir / "ticks.jsonl").read_text().splitlines()]
    return result, ticks


def test_run_succeeds_and_writes_result_and_ticks(data_dir, tmp_path, fake_backend, capsys):
    out = tmp_path / "run"
    code, stdout, _ = _run([str(data_dir / "run_ok.yaml"), "--backend", "fake", "--seed", "7",
                            "--out", str(out)], capsys)
    assert code == 0
    assert "SUCCESS" in stdout and "[ok  ] hand_q0_rad >= 0.4 (actual 0.5)" in stdout
    result, ticks = _read(out)
    assert result["success"] is True and result["status"] == "SUCCESS"
    assert result["seed"] == 7 and fake_backend["bundle"].info["seed"] == 7
    backend = fake_backend["bundle"].backend
    period = backend.control_period_s
    # Counter n=5 takes 5 ticks; MoveHand waits 0.2 s of backend time
    assert result["node_durations"]["/main/Counter"]["ticks"] == 5
    assert result["node_durations"]["/main/Counter"]["sim_s"] == pytest.approx(5 * period, abs=1e-6)
    move = result["node_durations"]["/main/timeout/MoveHand"]
    assert move["sim_s"] == pytest.approx(0.2, abs=period)
    assert result["ticks"] == backend.steps  # one step per tick
    assert result["sim_time_s"] == pytest.approx(backend.steps * period, abs=1e-6)
    assert result["realtime_factor"] == pytest.approx(result["sim_time_s"] / result["wall_time_s"],
                                                      rel=1e-2)
    assert result["metrics"]["hand_q0_rad"] == pytest.approx(0.5)
    assert [c["passed"] for c in result["criteria"]] == [True, True]
    assert backend.safe_calls == ["hold"] and backend.closed
    # ticks.jsonl: only status changes, in time order, with the selected blackboard values
    assert all(t["old"] != t["new"] for t in ticks)
    counter = [t for t in ticks if t["path"] == "/main/Counter"]
    assert [(t["old"], t["new"]) for t in counter] == [("INVALID", "RUNNING"), ("RUNNING", "SUCCESS")]
    assert counter[1]["blackboard"] == {"/count": 5, "/target": 0.25}
    assert counter[1]["t_s"] == pytest.approx(4 * period, abs=1e-6)
    # changes of one tick are listed parents first
    assert (ticks[0]["path"], ticks[0]["new"]) == ("/main", "RUNNING")
    last_tick = [t for t in ticks if t["tick"] == result["ticks"]]
    assert [(t["path"], t["new"]) for t in last_tick] == [
        ("/main", "SUCCESS"), ("/main/timeout", "SUCCESS"), ("/main/timeout/MoveHand", "SUCCESS")]
    times = [t["t_s"] for t in ticks]
    assert times == sorted(times)
    # why a leaf ended: its feedback message, in ticks.jsonl and in result.json
    check = [t for t in ticks if t["path"] == "/main/CheckValue" and t["new"] == "SUCCESS"]
    assert check[0]["message"] == "value=0.25"
    assert result["node_durations"]["/main/CheckValue"]["message"] == "value=0.25"
    assert "message" not in result["node_durations"]["/main"]   # composites have none


def test_exception_in_a_node_fails_it_and_leaves_the_backend_safe(data_dir, tmp_path, fake_backend,
                                                                  capsys):
    out = tmp_path / "run"
    code, stdout, err = _run([str(data_dir / "run_raise.yaml"), "--backend", "fake", "--out",
                              str(out)], capsys)
    assert code == 1
    assert "error in /main/Raise: RuntimeError: boom" in err
    result, ticks = _read(out)
    assert result["success"] is False and result["status"] == "ERROR"
    assert result["reason"] == "exception in /main/Raise: RuntimeError: boom"
    assert result["errors"][0]["path"] == "/main/Raise"
    raised = [t for t in ticks if t["path"] == "/main/Raise" and t["new"] == "FAILURE"]
    assert raised and raised[0]["error"] == "RuntimeError: boom"
    backend = fake_backend["bundle"].backend
    assert backend.safe_calls == ["open"]  # run.safe_policy: open
    assert backend._target_hand.tolist() == [0.0] * 8  # the hand was opened (MoveHand sent 0.6)
    assert result["node_durations"]["/main/Counter"]["ticks"] == 0  # never reached


def test_on_exception_continue_lets_the_tree_recover(data_dir, tmp_path, fake_backend, capsys):
    out = tmp_path / "run"
    code, _, _ = _run([str(data_dir / "run_fallback.yaml"), "--backend", "fake", "--out", str(out)],
                      capsys)
    result, _ = _read(out)
    assert code == 0 and result["status"] == "SUCCESS"
    assert result["errors"][0]["path"] == "/main/Raise"
    assert result["node_durations"]["/main/Counter"]["ticks"] == 2


def test_time_limit(write, tmp_path, fake_backend, capsys):
    p = write("forever.yaml", "tree: {skill: AlwaysRunning}\n")
    out = tmp_path / "run"
    code, _, _ = _run([str(p), "--backend", "fake", "--max-time", "0.5", "--out", str(out)], capsys)
    result, ticks = _read(out)
    assert code == 1 and result["status"] == "TIMEOUT"
    assert result["sim_time_s"] == pytest.approx(0.5, abs=1.5 / 90)
    assert result["reason"] == "time limit of 0.5 s reached"
    # stopped at the end: RUNNING -> INVALID is logged
    assert [(t["old"], t["new"]) for t in ticks] == [("INVALID", "RUNNING"), ("RUNNING", "INVALID")]
    assert fake_backend["bundle"].backend.safe_calls == ["hold"]


def test_success_needs_the_criteria_too(write, tmp_path, fake_backend, capsys):
    p = write("crit.yaml", "success:\n  - hand_q0_rad >= 0.4\n  - nothere == 1\n"
                           "  - seated_list contains fixture_2\n  - seated_list excludes clip_a\n"
                           "tree: {skill: Counter}\n")
    out = tmp_path / "run"
    code, stdout, _ = _run([str(p), "--backend", "fake", "--out", str(out)], capsys)
    result, _ = _read(out)
    assert code == 1 and result["status"] == "SUCCESS" and result["success"] is False
    assert "success criteria failed: hand_q0_rad >= 0.4 (actual 0.0)" in result["reason"]
    assert result["criteria"][1]["note"].startswith("metric not reported by the backend; "
                                                    "available: hand_q0_rad, seated.fixture_2")
    assert "[FAIL] hand_q0_rad >= 0.4" in stdout
    assert [c["passed"] for c in result["criteria"]] == [False, False, True, True]


def test_hardware_ignores_the_scene_with_a_warning(data_dir, tmp_path, fake_backend, capsys):
    out = tmp_path / "run"
    code, _, err = _run([str(data_dir / "with_includes.yaml"), "--backend", "hardware", "--out",
                         str(out), "--hardware-config", str(tmp_path / "hw.yaml")], capsys)
    assert "the scene: section is ignored on the hardware backend" in err
    result, _ = _read(out)
    assert any("ignored on the hardware backend" in n for n in result["notes"])
    assert fake_backend["bundle"].info["scene"] is False
    # the hardware factory gets its config file, and no scene or realtime override
    assert fake_backend["bundle"].info["options"] == ["hardware_config"]
    assert code == 0
    code, _, err = _run([str(data_dir / "run_ok.yaml"), "--backend", "fake", "--hardware-config",
                         "x.yaml"], capsys)
    assert code == 2 and "--hardware-config is only for --backend hardware" in err


def test_sim_backend_receives_the_scene(data_dir, tmp_path, fake_backend, capsys):
    out = tmp_path / "run"
    _run([str(data_dir / "with_includes.yaml"), "--backend", "fake", "--out", str(out)], capsys)
    assert fake_backend["bundle"].info["scene"] is True


def test_ctrl_c_makes_safe_and_ends_cleanly(write, tmp_path, fake_backend, monkeypatch, capsys):
    p = write("forever.yaml", "run: {safe_policy: open}\ntree: {skill: AlwaysRunning}\n")
    real_step = tt.FakeBackend.step

    def step(self):
        real_step(self)
        if self.steps == 10:
            raise KeyboardInterrupt

    monkeypatch.setattr(tt.FakeBackend, "step", step)
    out = tmp_path / "run"
    code, _, _ = _run([str(p), "--backend", "fake", "--out", str(out)], capsys)
    result, _ = _read(out)
    assert code == 130 and result["status"] == "INTERRUPTED"
    assert fake_backend["bundle"].backend.safe_calls == ["open"]
    assert result["ticks"] == 10


def test_setup_failure_is_reported(write, tmp_path, fake_backend, monkeypatch, capsys):
    def bad_setup(self, **kwargs):
        raise OSError("no device")

    monkeypatch.setattr(tt.Counter, "setup", bad_setup)
    p = write("t.yaml", "tree: {skill: Counter}\n")
    out = tmp_path / "run"
    code, _, _ = _run([str(p), "--backend", "fake", "--out", str(out)], capsys)
    result, _ = _read(out)
    assert code == 1 and result["status"] == "ERROR"
    assert result["reason"] == "setup of /Counter failed: OSError: no device"
    assert result["ticks"] == 0


def test_video_needs_a_renderer(write, tmp_path, fake_backend, capsys):
    p = write("t.yaml", "tree: {skill: Counter}\n")
    code, _, err = _run([str(p), "--backend", "fake", "--out", str(tmp_path / "r"), "--video",
                         str(tmp_path / "v.mp4")], capsys)
    assert code == 2 and "backend 'fake' cannot render video (no render_rgb)" in err
    code, _, err = _run([str(p), "--backend", "fake", "--video", str(tmp_path / "v.avi")], capsys)
    assert code == 2 and "--video: expected a .mp4 path" in err


def test_video_is_written_with_the_backend_renderer(write, tmp_path, fake_backend, monkeypatch,
                                                    capsys):
    cv2 = pytest.importorskip("cv2")

    def render_rgb(self, width, height, camera=None):
        img = np.zeros((height, width, 3), dtype=np.uint8)
        img[..., 0] = (self.steps * 8) % 256
        return img

    monkeypatch.setattr(tt.FakeBackend, "render_rgb", render_rgb, raising=False)
    p = write("t.yaml", "tree: {skill: Counter, params: {n: 30}}\n")
    video = tmp_path / "v.mp4"
    code, _, _ = _run([str(p), "--backend", "fake", "--out", str(tmp_path / "r"), "--video",
                       str(video)], capsys)
    assert code == 0
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    # 30 ticks at 90 Hz, a frame every 3 ticks at 30 fps, plus the first frame
    assert result["video"]["frames"] == 11
    cap = cv2.VideoCapture(str(video))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 11


def test_unknown_backend_and_bad_max_time(data_dir, capsys):
    code, _, err = _run([str(data_dir / "run_ok.yaml"), "--backend", "mars"], capsys)
    assert code == 2 and "--backend: unknown backend 'mars'; valid: hardware, sim" in err
    code, _, err = _run([str(data_dir / "run_ok.yaml"), "--max-time", "-1"], capsys)
    assert code == 2 and "--max-time must be a finite number of seconds > 0, got -1" in err


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_live_status_line_on_a_terminal(data_dir, fake_backend, monkeypatch):
    from routing.tree import runner
    from routing.tree.loader import load_tree

    clock = iter(range(0, 10**6))
    monkeypatch.setattr(runner.time, "perf_counter", lambda: next(clock) * 0.05)
    tty = _Tty()
    result = runner.run_tree(load_tree(data_dir / "run_ok.yaml"),
                             runner.RunConfig(backend="fake", status_stream=tty,
                                              log_stream=io.StringIO()))
    text = tty.getvalue()
    assert result["status"] == "SUCCESS"
    lines = [chunk for chunk in text.split("\r") if "real time]" in chunk]
    assert len(lines) >= 5
    assert "RUNNING  /main/Counter" in lines[0] and "real time]" in lines[0]
    assert any("/main/timeout/MoveHand" in chunk for chunk in lines)
    assert text.endswith("\r\x1b[K")  # the line is cleared before the summary


def test_exception_in_terminate_of_a_preempted_skill(write, tmp_path, fake_backend, capsys):
    """A timeout stops the running skill; its terminate() raises: logged with its path."""
    p = write("t.yaml", "run: {on_exception: continue}\ntree:\n  selector:\n"
                        "    - timeout: {skill: RaiseOnStop}\n      s: 0.05\n"
                        "    - skill: Counter\n      params: {n: 1}\n  name: main\n")
    out = tmp_path / "run"
    code, _, err = _run([str(p), "--backend", "fake", "--out", str(out)], capsys)
    result, ticks = _read(out)
    assert code == 0 and result["status"] == "SUCCESS"
    assert result["errors"][0]["path"] == "/main/timeout/RaiseOnStop"
    assert result["errors"][0]["error"] == "terminate() raised RuntimeError: stuck"
    assert "error in /main/timeout/RaiseOnStop: terminate() raised RuntimeError: stuck" in err
    line = [t for t in ticks if t["path"] == "/main/timeout/RaiseOnStop" and t["new"] == "INVALID"]
    assert line and line[0]["error"].endswith("stuck")
