"""FANUC Stream Motion (J519) driver against a J519 controller emulator on loopback UDP.

The emulator (``FakeJ519``, below) is our own model of the controller: it answers threshold
requests with a limit table, streams status packets every period after a start packet, checks
every packet it receives (sizes, types, versions, sequence numbers, one command per status, the
last flag, the stop packet), follows the commanded joints and enforces the limits it announced
by finite differences (a violation aborts the stream with an alarm, as the controller would).
It can drop, delay or swap status packets, report alarms, contact stops or safety scaling, and
go silent. Every loop is bounded in time (``max_runtime_s``).
"""

from __future__ import annotations

import importlib.util
import io
import socket
import struct
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

from routing.backend import HAND_JOINT_NAMES, TactileFrame
from routing.errors import BackendError, ConfigError
from routing.hardware.fanuc_stream_motion import (
    STREAM_MOTION_PORT,
    AxisLimits,
    FanucStreamMotionArm,
    JerkLimitedFollower,
    JointConvention,
    pack_command,
    unpack_status,
)

# The emulator lives beside the LEAP bus emulator (tests/hardware/), loaded by path.
_spec = importlib.util.spec_from_file_location(
    "j519_emulator", Path(__file__).with_name("hardware") / "j519_emulator.py")
j519_emulator = importlib.util.module_from_spec(_spec)
sys.modules.setdefault("j519_emulator", j519_emulator)
_spec.loader.exec_module(j519_emulator)
from j519_emulator import (  # noqa: E402
    ACC,
    FORCE,
    HOME_DEG,
    JERK,
    VEL,
    FakeJ519,
)


@pytest.fixture
def emulator_factory():
    made: list[FakeJ519] = []
    arms: list[FanucStreamMotionArm] = []

    def make(**kwargs) -> FakeJ519:
        emu = FakeJ519(**kwargs)
        made.append(emu)
        return emu

    def arm(emu: FakeJ519, **options) -> FanucStreamMotionArm:
        # deadman tolerances for a shared 2-core test machine (the emulator and the driver are
        # threads of one process): 6 windows of 3 periods = 144 ms; the defaults are 2 and 1.5
        opts = {"host": "127.0.0.1", "port": emu.port, "connect_timeout_s": 0.5,
                "max_missed_status": 5, "late_factor": 3.0}
        opts.update(options)
        a = FanucStreamMotionArm(**opts)
        arms.append(a)
        return a

    make.arm = arm
    yield make
    for a in arms:
        a.close()
    for emu in made:
        emu.close()


def wait_fault(arm: FanucStreamMotionArm, timeout_s: float = 2.0) -> str:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            arm.check()
        except BackendError as exc:
            return str(exc)
        time.sleep(0.002)
    raise AssertionError("the driver reported no fault")


def stream_targets(arm: FanucStreamMotionArm, q_of_t, duration_s: float) -> None:
    """Write targets at 90 Hz for ``duration_s`` (like the backend's control loop)."""
    t0 = time.monotonic()
    k = 0
    while (t := time.monotonic() - t0) < duration_s:
        arm.write(q_of_t(t))
        k += 1
        time.sleep(max(0.0, t0 + k / 90.0 - time.monotonic()))


def trajectory(emu: FakeJ519) -> np.ndarray:
    """The commanded joints (deg) in sequence order (the emulator checks that each status got
    one command, so consecutive rows are one period apart unless a status was dropped)."""
    cmds = sorted(emu.commands, key=lambda c: c["seq"])
    return np.array([c["joints"][:6] for c in cmds])


def consecutive_runs(emu: FakeJ519) -> list[np.ndarray]:
    """The commanded joints split where the sequence numbers are not consecutive."""
    cmds = sorted(emu.commands, key=lambda c: c["seq"])
    runs, cur, prev = [], [], None
    for c in cmds:
        if prev is not None and c["seq"] != prev + 1:
            runs.append(np.array(cur))
            cur = []
        cur.append(c["joints"][:6])
        prev = c["seq"]
    runs.append(np.array(cur))
    return runs


# --------------------------------------------------------------------------------------------
# packets
# --------------------------------------------------------------------------------------------
def test_command_packet_bytes():
    data = pack_command(3, 0x01020304, np.array([1.0, -2.5, 0, 0, 0, 90.0]), last=True)
    assert len(data) == 344
    assert data[:16] == bytes([0, 0, 0, 201, 0, 0, 0, 3, 1, 2, 3, 4, 1, 1, 0xFF, 0xFF])
    assert data[16:24] == struct.pack(">d", 1.0) == bytes.fromhex("3ff0000000000000")
    assert struct.unpack(">d", data[24:32])[0] == -2.5
    assert struct.unpack(">d", data[56:64])[0] == 90.0
    assert data[64:88] == bytes(24) and data[88:] == bytes(256)  # J7..J9 and I/O zero
    assert pack_command(3, 7, np.zeros(6), last=False)[12] == 0


def test_both_status_versions_decode():
    emu = FakeJ519.__new__(FakeJ519)  # only the packing, no socket
    emu.q, emu.stamp_ms, emu.not_ready, emu.alarm = HOME_DEG.copy(), 8, 0, None
    emu.override_from, emu.version = None, 3
    for with_force, size in ((True, 416), (False, 388)):
        emu.with_force = with_force
        data, ready = emu._status_bytes(5)
        assert len(data) == size and ready
        st = unpack_status(data)
        assert (st.sequence_no, st.status, st.time_stamp_ms) == (5, 0x05, 40)
        np.testing.assert_array_equal(st.joints_deg[:6], HOME_DEG)
        assert st.safety_scale == 100.0
        if with_force:
            np.testing.assert_allclose(st.force, FORCE)
            assert st.force_sensor_type == 1
        else:
            assert st.force is None and st.force_sensor_type is None
    with pytest.raises(ValueError, match="388 .*416"):
        unpack_status(bytes(100))


# --------------------------------------------------------------------------------------------
# the follower (no network)
# --------------------------------------------------------------------------------------------
def _differences(p: np.ndarray, dt: float):
    v = np.diff(p, axis=0) / dt
    return v, np.diff(v, axis=0) / dt, np.diff(v, 2, axis=0) / dt**2


@pytest.mark.parametrize("dt", [0.008, 0.004])
def test_follower_never_exceeds_limits_on_steps_and_reaches_them(dt):
    lim = AxisLimits(VEL.copy(), ACC.copy(), JERK.copy())
    f = JerkLimitedFollower(np.zeros(6), lim, dt)
    rng = np.random.default_rng(1)
    ps = [f.p.copy()]
    targets = rng.uniform(-40, 40, size=(12, 6))
    seg = int(3.0 / dt)  # 80 deg at a_max_eff 64 deg/s^2, 60 deg/s: ~2.3 s
    for target in targets:
        for _ in range(seg):
            ps.append(f.step(target))
    p = np.array(ps)
    v, a, j = _differences(p, dt)
    assert np.all(np.abs(v).max(axis=0) <= VEL * (1 + 1e-9))
    assert np.all(np.abs(a).max(axis=0) <= ACC * (1 + 1e-9))
    assert np.all(np.abs(j).max(axis=0) <= JERK * (1 + 1e-9))
    # the limits are used, not just respected: the large steps hit the velocity limit of some axis
    assert np.any(np.abs(v).max(axis=0) > 0.95 * VEL)
    assert np.abs(j).max() > 0.95 * JERK.min()
    # and each 3 s segment ends at rest on its target (no overshoot left, no chattering)
    for i, target in enumerate(targets):
        np.testing.assert_allclose(p[(i + 1) * seg], target, atol=1e-9)
        np.testing.assert_allclose(v[(i + 1) * seg - 1], 0.0, atol=1e-9)
    f2 = JerkLimitedFollower(np.zeros(6), lim, dt)
    for _ in range(int(3.0 / dt)):
        f2.step(targets[0])
    np.testing.assert_allclose(f2.p, targets[0], atol=1e-9)
    assert f2.at_rest()


def test_follower_tracks_a_90hz_ramp_with_a_pure_delay():
    lim = AxisLimits(VEL.copy(), ACC.copy(), JERK.copy())
    dt = 0.008
    f = JerkLimitedFollower(np.zeros(6), lim, dt)
    speed = np.array([10.0, -5.0, 8.0, 0.0, 3.0, -12.0])  # deg/s
    out = []
    for k in range(400):
        t = k * dt
        out.append(f.step(speed * t, speed))
    out = np.array(out)
    lag = f.delay_s
    k = 300
    np.testing.assert_allclose(out[k], speed * (k * dt - lag), atol=1e-6)


# --------------------------------------------------------------------------------------------
# joint convention against the project's MJCF model
# --------------------------------------------------------------------------------------------
def _model():
    mujoco = pytest.importorskip("mujoco")
    from sim.robot import ROBOT_XML

    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    return mujoco, m, mujoco.MjData(m)


def _arm_frames(mujoco, m, d, q_arm_rad):
    d.qpos[:] = 0.0
    for i in range(6):
        d.qpos[m.joint(f"joint_{i + 1}").qposadr[0]] = q_arm_rad[i]
    mujoco.mj_kinematics(m, d)
    axes = np.array([d.xaxis[m.joint(f"joint_{i + 1}").id] for i in range(6)])
    anchors = np.array([d.xanchor[m.joint(f"joint_{i + 1}").id] for i in range(6)])
    return axes, anchors


def test_default_convention_matches_fanuc_axes_on_the_mjcf_model():
    """At controller zero (FANUC's zero pose) the MJCF arm has the upper arm vertical, the
    forearm horizontal forward, and every joint turns positively about FANUC's axis
    (J1 +z, J2 +y, J3 -y, J4 -x, J5 -y, J6 -x with the base at the origin, x forward)."""
    mujoco, m, d = _model()
    conv = JointConvention()
    q0 = conv.to_model_rad(np.zeros(6))
    axes, anchors = _arm_frames(mujoco, m, d, q0)
    fanuc_axes = np.array([[0, 0, 1], [0, 1, 0], [0, -1, 0], [-1, 0, 0], [0, -1, 0], [-1, 0, 0]])
    np.testing.assert_allclose(axes, fanuc_axes, atol=1e-12)
    upper = anchors[2] - anchors[1]
    forearm = anchors[4] - anchors[3]
    np.testing.assert_allclose(upper / np.linalg.norm(upper), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(forearm / np.linalg.norm(forearm), [1, 0, 0], atol=1e-12)
    assert np.linalg.norm(upper) == pytest.approx(0.44) and np.linalg.norm(forearm) == \
        pytest.approx(0.42)  # LR Mate 200iD/7L
    # the paper's home pose is the controller's (0, 0, 0, 0, -90, 0): flange pointing down
    from routing.ik.experiments import INITIAL_Q_RAD

    np.testing.assert_allclose(conv.to_controller_deg(np.asarray(INITIAL_Q_RAD[:6])), HOME_DEG,
                               atol=1e-9)


@pytest.mark.parametrize("coupling", [0.0, 1.0])
def test_j23_coupling_is_the_forearm_angle_on_the_mjcf_model(coupling):
    """J2 is the upper arm's forward tilt from the vertical. j23_coupling 1: the controller's
    J3 is the forearm's elevation above the horizontal (FANUC's J2/J3 interaction); 0: J3 is
    that elevation plus J2 (the forearm's angle relative to the upper arm). Read from the
    model's joint anchors, for random poses."""
    mujoco, m, d = _model()
    conv = JointConvention(j23_coupling=coupling)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-1.2, 1.2, size=6)
        c = conv.to_controller_deg(q)
        _, anchors = _arm_frames(mujoco, m, d, q)
        upper = anchors[2] - anchors[1]
        forearm = anchors[4] - anchors[3]
        forward = np.array([np.cos(q[0]), np.sin(q[0]), 0.0])  # the arm's plane (J1 about +z)
        tilt = np.degrees(np.arctan2(upper @ forward, upper[2]))  # upper arm from vertical
        elevation = np.degrees(np.arctan2(forearm[2], forearm @ forward))  # forearm from horiz.
        assert c[1] == pytest.approx(tilt, abs=1e-9)
        expected = elevation if coupling else elevation + tilt
        assert c[2] == pytest.approx(expected, abs=1e-9)
        np.testing.assert_allclose(conv.to_model_rad(c), q, atol=1e-12)


def test_signs_and_offsets_round_trip():
    conv = JointConvention(signs=(1, -1, 1, -1, 1, -1), zero_offsets_deg=(0, 90, -10, 0, 0, 45),
                           j23_coupling=1.0)
    q = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    c = conv.to_controller_deg(q)
    d2 = -np.degrees(-0.2) + 90
    assert c[1] == pytest.approx(d2)
    assert c[2] == pytest.approx(np.degrees(0.3) - 10 - d2)
    assert c[5] == pytest.approx(-np.degrees(0.6) + 45)
    np.testing.assert_allclose(conv.to_model_rad(c), q, atol=1e-12)


# --------------------------------------------------------------------------------------------
# the driver against the emulator
# --------------------------------------------------------------------------------------------
def test_start_limits_motion_and_stop(emulator_factory):
    emu = emulator_factory()
    arm = emulator_factory.arm(emu, limit_fraction=0.8, max_speed_deg_s=50.0)
    # 18 threshold requests (6 axes x velocity, acceleration, jerk), then the start packet
    reqs = emu.threshold_requests
    assert [(r[2], r[3]) for r in reqs] == [(a, k) for a in range(1, 7) for k in (0, 1, 2)]
    assert all(r[:2] == (3, 1) for r in reqs)
    first = [d for _, d in emu.received if len(d) != 16]
    assert first[0] == bytes.fromhex("0000000200000003")     # stop (clears an old stream)
    assert first[1] == bytes.fromhex("000000c800000003")     # start, version 3
    np.testing.assert_allclose(arm.limits.velocity, np.minimum(VEL * 0.8, 50.0))
    np.testing.assert_allclose(arm.limits.acceleration, ACC * 0.8)
    np.testing.assert_allclose(arm.limits.jerk, JERK * 0.8)
    # read(): the measured joints in the model convention, with the controller's stamp
    q, dq = arm.read()
    np.testing.assert_allclose(q, np.radians(HOME_DEG), atol=1e-7)
    st = arm.status()
    np.testing.assert_allclose(st.force, FORCE)
    np.testing.assert_allclose(st.currents_a, 0.01 * HOME_DEG, atol=1e-7)
    assert abs(st.stamp_s - st.sequence_no * 0.008) < 0.1  # the emulator's clock, in ms
    # a smooth 90 Hz motion of every joint, then a hold
    q0 = np.radians(HOME_DEG)
    amp = np.radians([20.0, -10.0, 15.0, 30.0, -20.0, 40.0])
    stream_targets(arm, lambda t: q0 + amp * np.sin(np.pi * min(t, 1.0) / 2.0), 1.6)
    assert emu.wait(lambda: np.abs(emu.q - np.degrees(q0 + amp)).max() < 1e-9, 2.0)
    time.sleep(0.05)
    q, dq = arm.read()  # float32 angles in the status packet: ~1e-7 rad
    np.testing.assert_allclose(q, q0 + amp, atol=1e-6)
    np.testing.assert_allclose(dq, 0.0, atol=1e-9)
    n_stops = len(emu.stops)  # the stop packet the driver sends at start-up is one already
    arm.stop()
    assert emu.wait(lambda: len(emu.stops) > n_stops and emu.last_flag_seq is not None)
    # every ready status got exactly one command with its sequence number; the last one is
    # flagged and followed by the stop packet
    assert emu.violations == []
    assert emu.unanswered() == [] and set(emu.answers.values()) == {1}
    assert emu.commands[-1]["last"] == 1 and all(c["last"] == 0 for c in emu.commands[:-1])
    assert emu.commands[-1]["seq"] == max(emu.status_sent)
    np.testing.assert_array_equal(emu.commands[-1]["joints"], emu.commands[-2]["joints"])
    assert emu.stops[-1] >= emu.commands[-1]["t"]
    # the trajectory the controller saw: within the limits the driver uses, and using them
    v, a, j = _differences(trajectory(emu), 0.008)
    assert np.all(np.abs(v).max(axis=0) <= arm.limits.velocity * (1 + 1e-9))
    assert np.all(np.abs(a).max(axis=0) <= arm.limits.acceleration * (1 + 1e-9))
    assert np.all(np.abs(j).max(axis=0) <= arm.limits.jerk * (1 + 1e-9))
    assert np.abs(v[:, 5]).max() > 30.0  # J6 moved 40 deg in ~1 s
    with pytest.raises(BackendError, match="stopped"):
        arm.write(q0)


def test_a_large_step_is_followed_within_the_limits(emulator_factory):
    emu = emulator_factory(with_force=False)
    arm = emulator_factory.arm(emu, limit_fraction=1.0, max_speed_deg_s=1000.0)
    assert arm.status().force is None
    target = np.radians(HOME_DEG + [45.0, -30.0, 30.0, 90.0, 60.0, -120.0])
    arm.write(target)  # one jump, no interpolation
    assert emu.wait(lambda: np.abs(emu.q - np.degrees(target)).max() < 1e-6, 5.0)
    n_stops = len(emu.stops)  # the driver's start-up stop packet is one already
    arm.stop()
    assert emu.wait(lambda: len(emu.stops) > n_stops)
    assert emu.violations == [] and emu.alarm is None
    # with limit_fraction 1 the peaks reach the controller's own limits, never beyond
    assert np.all(emu.max_vel <= VEL * (1 + 1e-9)) and np.all(emu.max_jerk <= JERK * (1 + 1e-9))
    np.testing.assert_allclose(emu.max_vel[[3, 5]], VEL[[3, 5]], rtol=1e-6)  # J4, J6: long moves
    assert np.all(emu.max_jerk > 0.5 * JERK), emu.max_jerk / JERK


def test_emulator_aborts_on_a_violation_and_the_driver_fails(emulator_factory):
    """Shows the emulator's limit check bites: the driver's limit table is made too large
    (monkeypatched), the emulator raises its alarm and the driver reports it."""
    emu = emulator_factory()
    arm = emulator_factory.arm(emu, limit_fraction=1.0, max_speed_deg_s=1000.0)
    arm._follower.lim = AxisLimits(VEL * 3, ACC * 3, JERK * 3)
    arm._follower.a_max_eff = ACC * 3
    arm.write(np.radians(HOME_DEG + 60.0))
    reason = wait_fault(arm)
    assert "in error" in reason and emu.alarm is not None and "limit exceeded" in emu.alarm


@pytest.mark.parametrize("fault, expected, smooth", [
    ({"drop": (30,)}, "sequence gap: got 31, expected 30", True),
    ({"swap": (30,)}, "sequence gap: got 31, expected 30", True),
    ({"override_from": (30, {"robot_status": 0x01})}, "in error (alarm)", True),
    ({"override_from": (30, {"robot_status": 0x04})}, "e-stopped", True),
    ({"override_from": (30, {"status": 0x04})}, "not ready for commands (status 0x04)", False),
    ({"override_from": (30, {"contact_stop": 2})}, "contact stop (STOP)", True),
    ({"override_from": (30, {"safety_scale": 50.0})}, "scaled by the safety function", True),
    ({"late": {k: 0.05 for k in range(30, 36)}}, "status packets late", True),
])
def test_faults_end_the_stream_with_a_reason(emulator_factory, fault, expected, smooth):
    """Each fault: a clear reason from read/write/check; a smooth stop with the last command
    flagged while the controller is ready (none when it says it is not); the stop packet."""
    emu = emulator_factory(**fault)
    arm = emulator_factory.arm(emu)
    arm.write(np.radians(HOME_DEG + [5.0, 0, 0, 0, 0, 0]))
    reason = wait_fault(arm)
    assert expected in reason
    for call in (arm.read, arm.check, lambda: arm.write(np.radians(HOME_DEG))):
        with pytest.raises(BackendError, match="FANUC Stream Motion"):
            call()
    assert emu.wait(lambda: len(emu.stops) >= 2)  # the initial clear + the final stop
    assert emu.stops[-1] >= emu.commands[-1]["t"]
    assert (emu.last_flag_seq is not None) == smooth
    if smooth:
        assert emu.commands[-1]["last"] == 1
        last_run = consecutive_runs(emu)[-1]
        assert len(last_run) >= 2  # answered statuses while braking
        np.testing.assert_allclose(last_run[-1], last_run[-2], atol=1e-9)  # at rest when last
    assert emu.violations == []  # one command per ready status, nothing after the last one
    for run in consecutive_runs(emu):  # the smooth stop respected the limits too
        v, a, j = _differences(run, 0.008)
        assert np.all(np.abs(j) <= arm.limits.jerk * (1 + 1e-9))
        assert np.all(np.abs(a) <= arm.limits.acceleration * (1 + 1e-9))


def test_one_late_status_is_tolerated(emulator_factory):
    emu = emulator_factory(late={30: 0.04})
    arm = emulator_factory.arm(emu)
    assert emu.wait(lambda: emu.seq > 60)
    arm.check()
    assert arm.late_count >= 1 and arm.max_gap_s >= 0.04
    n_stops = len(emu.stops)  # the driver's start-up stop packet is one already
    arm.stop()
    assert emu.wait(lambda: len(emu.stops) > n_stops) and emu.violations == []


def test_a_starved_sender_thread_is_a_fault(emulator_factory):
    """Packets waiting in the socket (the driver's thread did not run) are late by the
    controller's time stamps even though they arrive back to back."""
    emu = emulator_factory()
    arm = emulator_factory.arm(emu)
    assert emu.wait(lambda: arm._period_checked)  # stamps checked: lateness by stamps is on
    real_recv = arm._recv
    state = {"n": 0}

    def stalled_recv(timeout_s):
        state["n"] += 1
        if state["n"] == 5:
            time.sleep(0.3)  # the thread is held (GIL, scheduler) for 300 ms
        return real_recv(timeout_s)

    arm._recv = stalled_recv
    reason = wait_fault(arm)
    assert "late" in reason and arm.max_lateness_s > 0.1


@pytest.mark.parametrize("max_missed, late_factor", [(2, 1.5), (5, 3.0)])
def test_silent_controller_is_detected_quickly(emulator_factory, max_missed, late_factor):
    emu = emulator_factory(silent_after=30)
    arm = emulator_factory.arm(emu, max_missed_status=max_missed, late_factor=late_factor)
    reason = wait_fault(arm)
    t_fault = time.monotonic()
    assert f"max_missed_status={max_missed}" in reason
    silent_since = emu.status_sent[30]
    bound = (max_missed + 1) * late_factor * 0.008
    assert bound - 0.004 < t_fault - silent_since < bound + 0.2  # generous: loaded machine
    assert emu.wait(lambda: len(emu.stops) >= 2)
    assert emu.last_flag_seq is None  # nothing left to answer: the stream is cut


def test_period_mismatch_is_a_fault(emulator_factory):
    emu = emulator_factory(stamp_ms=4)
    arm = emulator_factory.arm(emu, period_ms=8)
    assert "period is 4 ms" in wait_fault(arm)


def test_no_controller_and_never_ready_are_clear_errors(emulator_factory):
    emu = emulator_factory(answer_thresholds=False)
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="no answer to the velocity limit request of axis 1"):
        emulator_factory.arm(emu, connect_timeout_s=0.05)
    assert time.monotonic() - t0 < 1.0
    closed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    closed.bind(("127.0.0.1", 0))
    port = closed.getsockname()[1]
    closed.close()  # nothing listens there: ICMP port unreachable
    with pytest.raises(BackendError, match=f"127.0.0.1:{port}"):
        FanucStreamMotionArm(host="127.0.0.1", port=port, connect_timeout_s=0.05)
    emu2 = emulator_factory(not_ready=10**6)
    with pytest.raises(BackendError, match="never became ready"):
        emulator_factory.arm(emu2)
    assert emu2.stops  # the stream it started is stopped again


@pytest.mark.parametrize("options, message", [
    ({}, "arm.options.host"),
    ({"host": "x", "speed": 1}, "unknown key(s) ['speed']"),
    ({"host": "x", "period_ms": 5}, "period_ms: 4 or 8"),
    ({"host": "x", "joint_signs": [1, 1, 1]}, "joint_signs: expected 6"),
    ({"host": "x", "joint_signs": [1, 1, 2, 1, 1, 1]}, "must be 1 or -1"),
    ({"host": "x", "limit_fraction": 1.5}, "limit_fraction"),
    ({"host": "x", "port": "60015"}, "arm.options.port"),
])
def test_bad_options_are_config_errors(options, message):
    with pytest.raises(ConfigError) as info:
        FanucStreamMotionArm(**options)
    assert message in str(info.value)


def test_default_port_is_60015():
    assert STREAM_MOTION_PORT == 60015


# --------------------------------------------------------------------------------------------
# a tree on the hardware backend with this arm
# --------------------------------------------------------------------------------------------
class _FakeHand:
    """A HandDriver (routing.hardware) that holds whatever it is sent."""

    def __init__(self):
        self.q = np.zeros(len(HAND_JOINT_NAMES))

    @property
    def reading(self):
        from routing.hardware.leap_hand import HandReading

        n = len(HAND_JOINT_NAMES)
        return HandReading(self.q.copy(), np.zeros(n), np.zeros(n), time.monotonic())

    def arm_watchdog(self):
        pass

    def cycle(self, q_target_rad, budget_s):
        if q_target_rad is not None:
            self.q = np.array(q_target_rad, float)
        return self.reading

    def make_safe(self, policy, q_hold_rad, q_open_rad):
        return []

    def relax(self):
        return []

    def close(self):
        pass


class _FakeTactile:
    def __init__(self, i):
        self.i = i

    def latest(self):
        return TactileFrame(sensor=self.i, depth=np.zeros((240, 320), np.float32), stamp_s=0.0)

    def close(self):
        pass


def _run_tree_on_hardware(monkeypatch, tmp_path: Path, emu: FakeJ519, tree_yaml: str):
    pytest.importorskip("pinocchio")
    from routing import backend as backend_mod
    from routing.backend import BackendBundle
    from routing.hardware import HardwareBackend, limits_from_model
    from routing.tree import runner
    from routing.tree.loader import load_tree
    from sim.robot import ROBOT_XML

    path = tmp_path / "t.yaml"
    path.write_text(tree_yaml)
    tree = load_tree(path)  # before the stream starts, as `routing run` does
    arm = FanucStreamMotionArm(host="127.0.0.1", port=emu.port, connect_timeout_s=0.5,
                               max_speed_deg_s=60.0, max_missed_status=5, late_factor=3.0)

    def create(**_):
        hw = HardwareBackend(arm, _FakeHand(), (_FakeTactile(0), _FakeTactile(1)),
                             limits_from_model(ROBOT_XML), ROBOT_XML)
        return BackendBundle(backend=hw, ground_truth=None, info={})

    module = types.ModuleType("_fanuc_test_backend")
    module.create = create
    monkeypatch.setitem(sys.modules, "_fanuc_test_backend", module)
    monkeypatch.setitem(backend_mod.BACKEND_FACTORIES, "hardware", "_fanuc_test_backend:create")
    result = runner.run_tree(tree, runner.RunConfig(backend="hardware",
                                                               log_stream=io.StringIO()))
    return result, arm


TREE_HOME = """
tree:
  sequence:
    - skill: MoveTo
      params: {pose: home, duration_s: 1.0}
  name: main
"""


def test_a_tree_runs_on_the_hardware_backend_with_the_fanuc_arm(monkeypatch, tmp_path,
                                                               emulator_factory):
    start = HOME_DEG + [10.0, -5.0, 5.0, 0.0, 10.0, 0.0]
    emu = emulator_factory(start_deg=start)
    result, arm = _run_tree_on_hardware(monkeypatch, tmp_path, emu, TREE_HOME)
    assert result["status"] == "SUCCESS", result["reason"]
    np.testing.assert_allclose(emu.q, HOME_DEG, atol=0.05)  # the arm reached home
    assert emu.wait(lambda: emu.stops and emu.last_flag_seq is not None)
    assert emu.violations == [] and arm._closed


def test_a_controller_alarm_mid_tree_never_ends_in_success(monkeypatch, tmp_path,
                                                          emulator_factory):
    start = HOME_DEG + [10.0, -5.0, 5.0, 0.0, 10.0, 0.0]
    emu = emulator_factory(start_deg=start, override_from=(60, {"robot_status": 0x01}))
    result, _ = _run_tree_on_hardware(monkeypatch, tmp_path, emu, TREE_HOME)
    assert result["status"] == "FAILURE" and not result["success"]
    assert result["reason"].startswith("hardware fault: arm: FANUC Stream Motion: "
                                       "controller in error (alarm)"), result["reason"]


def test_the_documented_hardware_file_block_loads_and_drives_the_emulator(tmp_path,
                                                                          emulator_factory):
    """The YAML block of docs/fanuc.md: HardwareConfig parses it, arm.driver resolves to this
    class and its options construct a working driver (host/port pointed at the emulator)."""
    import re

    from routing.hardware.backend import HardwareConfig, _load_object

    doc = (Path(__file__).resolve().parents[1] / "docs" / "fanuc.md").read_text()
    block = re.search(r"```yaml\n(.*?)```", doc, re.S).group(1)
    path = tmp_path / "hw.yaml"
    path.write_text(block)
    cfg = HardwareConfig.load(path)
    cls = _load_object(cfg.arm_driver, "arm.driver")
    assert cls is FanucStreamMotionArm
    assert cfg.arm_options["port"] == STREAM_MOTION_PORT
    emu = emulator_factory()
    options = dict(cfg.arm_options, host="127.0.0.1", port=emu.port)
    arm = cls(**options)
    try:
        np.testing.assert_allclose(arm.read()[0], np.radians(HOME_DEG), atol=1e-6)
        assert arm.max_missed == 2 and arm.late_factor == 1.5 and arm.convention.j23_coupling == 0
    finally:
        arm.close()
    assert emu.wait(lambda: emu.last_flag_seq is not None and emu.stops)


def test_a_process_that_exits_without_close_still_stops_the_arm(emulator_factory):
    import subprocess

    emu = emulator_factory()
    code = ("import numpy as np\n"
            "from routing.hardware.fanuc_stream_motion import FanucStreamMotionArm\n"
            f"arm = FanucStreamMotionArm(host='127.0.0.1', port={emu.port}, "
            "max_missed_status=5, late_factor=3.0)\n"
            "arm.write(arm.read()[0] + np.radians(3.0))\n"
            "import time; time.sleep(0.3)\n")  # exits with the arm moving, no close()
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", code], cwd=root, timeout=60,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert emu.wait(lambda: emu.last_flag_seq is not None and len(emu.stops) >= 2)
    assert emu.violations == [] and emu.commands[-1]["last"] == 1


def test_a_4ms_controller(emulator_factory):
    emu = emulator_factory(period_ms=4)
    arm = emulator_factory.arm(emu, period_ms=4, max_missed_status=10)
    target = np.radians(HOME_DEG + [8.0, -4.0, 4.0, 10.0, 6.0, -10.0])
    arm.write(target)
    assert emu.wait(lambda: np.abs(emu.q - np.degrees(target)).max() < 1e-6, 3.0)
    n_stops = len(emu.stops)  # the driver's start-up stop packet is one already
    arm.stop()
    assert emu.wait(lambda: len(emu.stops) > n_stops and emu.last_flag_seq is not None)
    assert emu.violations == [] and emu.unanswered() == []
    v, a, j = _differences(trajectory(emu), 0.004)  # the emulator checks at 4 ms, too
    assert np.all(np.abs(j).max(axis=0) <= arm.limits.jerk * (1 + 1e-9))
    assert np.abs(v).max() > 0.9 * arm.limits.velocity.min()
