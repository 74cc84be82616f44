"""A tree run on the hardware backend (real `create()`, the LEAP driver on the bus emulator, a
fake arm and fake cameras): a fault ends the run FAILURE within 100 ms with the hand left per
the safe policy; a failed start undoes what it started."""

from __future__ import annotations

import json
import sys
import threading
import time
import types

import numpy as np
import py_trees
import pytest

from routing.app import create_hardware
from routing.errors import BackendError
from routing.hardware.leap_hand import ADDR_GOAL_POSITION, ADDR_TORQUE_ENABLE, rad_to_ticks
from routing.tactile import gelsight_mini
from routing.tree import testing as tree_testing
from routing.tree.loader import load_tree
from routing.tree.registry import unregister_skill
from routing.tree.runner import RunConfig, run_tree

ACTIVE_IDS = (1, 0, 2, 3, 12, 13, 14, 15)


class FakeArm:
    instances: list[FakeArm] = []

    def __init__(self, **options):
        self.options = options
        self.stopped = self.closed = False
        FakeArm.instances.append(self)

    def read(self):
        return np.zeros(6), np.zeros(6)

    def write(self, q):
        pass

    def stop(self):
        self.stopped = True

    def close(self):
        self.closed = True


class FakeGelSight:
    """Stands in for GelSightMiniDriver; device "missing" fails like an absent camera."""

    instances: list[FakeGelSight] = []

    def __init__(self, sensor, device, depth_model, clock, **options):
        if device == "missing":
            raise BackendError(f"GelSight {sensor}: cannot open camera {device!r}")
        self.sensor, self.released = sensor, False
        FakeGelSight.instances.append(self)

    def latest(self):
        return None

    def wait_ready(self):
        return None

    def close(self):
        self.released = True


@pytest.fixture
def devices(monkeypatch):
    module = types.ModuleType("leap_run_fakes")
    module.FakeArm = FakeArm
    module.depth = lambda image: np.zeros((240, 320), np.float32)
    monkeypatch.setitem(sys.modules, "leap_run_fakes", module)
    monkeypatch.setattr(gelsight_mini, "GelSightMiniDriver", FakeGelSight)
    FakeArm.instances.clear()
    FakeGelSight.instances.clear()
    tree_testing.register_testing_skills()
    py_trees.blackboard.Blackboard.clear()
    yield
    for cls in tree_testing.TESTING_SKILLS:
        unregister_skill(cls.SPEC.name)
    py_trees.blackboard.Blackboard.clear()


def hardware_file(tmp_path, emu, extra="", cameras=("cam0", "cam1"), watchdog_s=0.05,
                  arm='{driver: "leap_run_fakes:FakeArm", options: {host: test}}'):
    import dxl_emulator

    f = tmp_path / "hw.yaml"
    f.write_text(f"""arm: {arm}
hand: {{port: {emu.path}, reply_timeout_ms: {dxl_emulator.TEST_REPLY_TIMEOUT_MS}, \
startup_reply_timeout_ms: {dxl_emulator.TEST_STARTUP_TIMEOUT_MS}, \
servo_timeout_s: {watchdog_s}, max_cycle_late_s: {watchdog_s}}}
tactile: {{devices: {list(cameras)}, depth_model: "leap_run_fakes:depth"}}
{extra}""")
    return f


def tree_file(tmp_path, policy, then="- skill: AlwaysRunning"):
    f = tmp_path / "grip.yaml"
    f.write_text(f"""name: grip_and_wait
run: {{max_time_s: 4.0, safe_policy: {policy}}}
tree:
  sequence:
    - skill: MoveHand
      params: {{q_rad: 0.4, duration_s: 0.2}}
    {then}
  name: main
""")
    return load_tree(f)


def run_with_fault(tmp_path, emu, policy, fault, extra="", then="- skill: AlwaysRunning",
                   watchdog_s=0.05):
    """Run the tree and inject ``fault`` 0.5 s after the control loop's first sync write.

    On a heavily loaded machine the watchdog may end a run before the fault (a stalled emulator
    or test process looks like a dead bus; the run then ends FAILURE, as it should): such a run is
    repeated, at most 3 times in all."""
    hw = hardware_file(tmp_path, emu, extra, watchdog_s=watchdog_s)
    early = []
    for attempt in range(3):
        out = tmp_path / f"out{attempt}"
        cfg = RunConfig(backend="hardware", hardware_config=hw, out_dir=out)
        stop = threading.Event()
        injected: list[float] = []
        n0 = len(emu.log())

        def inject(n0=n0, stop=stop, injected=injected) -> None:
            while not stop.is_set() and not any(inst == 0x83 for _, inst, *_ in emu.log()[n0:]):
                time.sleep(0.02)
            if not stop.wait(0.5):
                injected.append(time.monotonic())
                fault()

        thread = threading.Thread(target=inject, daemon=True)
        thread.start()
        try:
            result = run_tree(tree_file(tmp_path, policy, then), cfg)
        finally:
            stop.set()
            thread.join()
        if injected:
            result["test_fault_clock_s"] = injected[0]
            return result, json.loads((out / "result.json").read_text())
        assert result["status"] == "FAILURE" and result["reason"].startswith("hardware fault"), result
        early.append(result["reason"])
    raise AssertionError(f"every run ended before the fault was injected: {early}")


def test_dead_bus_ends_the_run_failure_within_100_ms(tmp_path, emu, devices):
    emu.set(1, stop_ticks=int(rad_to_ticks(0.2)))  # the cable stops the index finger at 0.2 rad
    result, on_disk = run_with_fault(tmp_path, emu, "hold", lambda: emu.silent_after(0))
    silent = emu.info()["silent_since"]
    assert silent is not None
    assert result["success"] is False and result["status"] == "FAILURE"
    assert result["reason"].startswith("hardware fault: servo ")
    assert "no good reply" in result["reason"] and "There is no status packet!" in result["reason"]
    assert "(126, 10 bytes)" in result["reason"]
    info = result["backend_info"]
    assert info["fault_clock_s"] - silent < 0.1  # the watchdog tripped ...
    assert info["safe_done_clock_s"] - silent < 0.1  # ... and the safe policy ran, within 100 ms
    assert info["safe_policy_applied"] == "hold" and result["safe_policy"] == "hold"
    assert "not confirmed" in result["make_safe_error"]  # nobody can confirm on a dead bus
    assert on_disk["status"] == "FAILURE" and on_disk["reason"] == result["reason"]
    # before the bus died the last goals sent were the commanded ones (not the measured 0.2)
    assert emu.written(ADDR_GOAL_POSITION, 1)[-1] == rad_to_ticks(0.4)
    assert FakeArm.instances[0].stopped and FakeArm.instances[0].closed


def test_a_tree_that_would_succeed_on_a_dead_bus_ends_failure(tmp_path, emu, devices):
    # MoveHand only waits: without the watchdog this tree succeeds at 1.2 s although the bus
    # went silent at 0.5 s (the run of the issue ended SUCCESS with exit code 0)
    then = "- skill: MoveHand\n      params: {q_rad: 0.3, duration_s: 1.0}"
    result, _ = run_with_fault(tmp_path, emu, "hold", lambda: emu.silent_after(0), then=then)
    assert result["status"] == "FAILURE" and result["success"] is False
    assert result["reason"].startswith("hardware fault: servo ")
    assert result["sim_time_s"] < 1.0  # ended by the watchdog, not by the tree


@pytest.mark.parametrize("policy, extra", [("hold", ""), ("open", ""), ("hold", "safe_policy: relax")])
def test_dead_servo_fails_the_run_and_the_others_are_left_per_policy(tmp_path, emu, devices,
                                                                     policy, extra):
    emu.set(1, stop_ticks=int(rad_to_ticks(0.2)))
    # (a lenient watchdog: this test is about the policies, the timing is tested above)
    result, _ = run_with_fault(tmp_path, emu, policy, lambda: emu.set(9, dead=True), extra,
                               watchdog_s=0.15)
    assert result["status"] == "FAILURE"
    assert result["reason"].startswith("hardware fault: servo 9: no good reply for ")
    assert "(watchdog limit 150 ms)" in result["reason"]
    assert result["backend_info"]["safe_done_clock_s"] - result["test_fault_clock_s"] < 0.3
    applied = result["backend_info"]["safe_policy_applied"]
    assert applied == ("relax" if extra else policy)
    assert result["make_safe_error"].count("servo 9: ") == 1  # only the dead one is not confirmed
    live = [i for i in range(16) if i != 9]
    if applied == "relax":
        assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in live)
    elif applied == "hold":  # the commanded target, force offset included (finger stopped at 0.2)
        assert emu.reg(1, ADDR_GOAL_POSITION, 4) == rad_to_ticks(0.4)
        assert abs(emu.reg(1, 132, 4) - rad_to_ticks(0.2)) <= 1
        assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 1 for i in live)
    else:  # open: index and thumb straight
        assert all(emu.reg(i, ADDR_GOAL_POSITION, 4) == 2048 for i in ACTIVE_IDS)


def test_failed_start_with_a_dead_servo_stops_the_arm_and_opens_no_camera(tmp_path, emu, devices):
    emu.set(5, dies_on_torque_on=True)
    with pytest.raises(BackendError) as info:
        create_hardware(hardware_config=hardware_file(tmp_path, emu))
    msg = str(info.value)
    assert msg.startswith(f"hardware start failed at LEAP Hand on {emu.path}: LEAP Hand start failed: "
                          "servo 5: writing Torque Enable (64) = 1 failed")
    assert "torque off on servo(s) 0-4, 12-15" in msg and msg.endswith("undone: arm stopped and closed")
    assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in range(16))
    arm = FakeArm.instances[0]
    assert arm.stopped and arm.closed and not FakeGelSight.instances


def test_failed_start_with_a_missing_camera_undoes_hand_arm_and_first_camera(tmp_path, emu, devices):
    with pytest.raises(BackendError) as info:
        create_hardware(hardware_config=hardware_file(tmp_path, emu, cameras=("cam0", "missing")))
    msg = str(info.value)
    assert msg.startswith("hardware start failed at GelSight Minis (tactile:): GelSight 1: "
                          "cannot open camera 'missing'; undone: GelSight 0 released; ")
    assert msg.endswith(f"also undone: hand torqued off and {emu.path} closed, "
                        "arm stopped and closed")
    assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in range(16))
    assert FakeGelSight.instances[0].released
    assert FakeArm.instances[0].stopped and FakeArm.instances[0].closed


def test_a_healthy_run_reads_present_current_through_the_backend(tmp_path, emu, devices):
    emu.set(1, stop_ticks=int(rad_to_ticks(0.2)))
    bundle = create_hardware(hardware_config=hardware_file(tmp_path, emu))
    backend = bundle.backend
    try:
        backend.command_hand(np.full(8, 0.4))
        for _ in range(30):
            backend.step()
        currents = backend.hand_currents_ma()
        assert currents[0] == emu.reg(1, 126, 2, signed=True) > 100  # pushing against the cable
        assert backend.fault() is None
        assert backend.hand_state().positions_rad[0] == pytest.approx(0.2, abs=2e-3)
        backend.make_safe("hold")
    finally:
        backend.close()


def test_the_fanuc_arm_and_the_leap_bus_together_a_controller_alarm_ends_failure(tmp_path, emu,
                                                                               devices):
    """The real FANUC Stream Motion driver against the J519 emulator and the real LEAP driver
    against the bus emulator, in one tree run: the controller's alarm (status packet 60, ~0.5 s)
    ends the run FAILURE through the backend's fault, and the hand is left per the hold policy
    (the commanded 0.4 rad goals, not the measured 0.2 rad)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("j519_emulator",
                                                  Path(__file__).with_name("j519_emulator.py"))
    j519 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(j519)
    emu.set(1, stop_ticks=int(rad_to_ticks(0.2)))
    controller = j519.FakeJ519(override_from=(60, {"robot_status": 0x01}))
    try:
        arm = ('{driver: "routing.hardware.fanuc_stream_motion:FanucStreamMotionArm", options: '
               f'{{host: 127.0.0.1, port: {controller.port}, connect_timeout_s: 0.5, '
               'max_missed_status: 5, late_factor: 3.0}}')
        hw = hardware_file(tmp_path, emu, watchdog_s=0.15, arm=arm)
        cfg = RunConfig(backend="hardware", hardware_config=hw, out_dir=tmp_path / "out")
        result = run_tree(tree_file(tmp_path, "hold"), cfg)
    finally:
        controller.close()
    assert result["status"] == "FAILURE" and result["success"] is False
    assert result["reason"].startswith(
        "hardware fault: arm: FANUC Stream Motion: controller in error (alarm)"), result["reason"]
    assert result["backend_info"]["safe_policy_applied"] == "hold"
    assert emu.written(ADDR_GOAL_POSITION, 1)[-1] == rad_to_ticks(0.4)
    assert controller.violations == []  # the stream stayed within the announced limits
