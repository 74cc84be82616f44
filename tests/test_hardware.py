"""Hardware backend logic with fake devices: clipping, 90 Hz limiting, Dynamixel units, config."""

from __future__ import annotations

import types

import numpy as np
import pytest

from routing.backend import HAND_JOINT_NAMES, JointLimits, TactileFrame
from routing.errors import BackendError, ConfigError
from routing.hardware import (
    ADDR_GOAL_POSITION,
    ADDR_POSITION_I_GAIN,
    HardwareBackend,
    HardwareConfig,
    LeapHandDriver,
    LeapHandSettings,
    create,
    rad_to_ticks,
    ticks_to_rad,
)


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t

    def sleep(self, dt):
        self.t += dt


class FakeDevice:
    def __init__(self, n):
        self.q = np.zeros(n)
        self.writes = []
        self.stopped = self.relaxed = self.closed = False

    def read(self):
        return self.q.copy(), np.zeros_like(self.q)

    def write(self, q):
        self.writes.append(np.array(q))

    def stop(self):
        self.stopped = True

    def relax(self):
        self.relaxed = True

    def close(self):
        self.closed = True


class FakeTactile:
    def __init__(self, i):
        self.i = i

    def latest(self):
        return TactileFrame(sensor=self.i, depth=np.zeros((240, 320), np.float32), stamp_s=0.0)

    def close(self):
        pass


def make_backend():
    clock = FakeClock()
    limits = JointLimits(-np.ones(14), np.ones(14), np.ones(14))
    arm, hand = FakeDevice(6), FakeDevice(8)
    backend = HardwareBackend(arm, hand, (FakeTactile(0), FakeTactile(1)), limits, model_path=None,
                              clock=clock, sleep=clock.sleep)
    return backend, arm, hand, clock


def test_commands_are_clipped_and_reported():
    backend, arm, hand, _ = make_backend()
    report = backend.command_arm(np.array([2.0, 0, 0, 0, 0, -3.0]))
    assert report.clipped == ("joint_1", "joint_6")
    np.testing.assert_allclose(arm.writes[-1], [1, 0, 0, 0, 0, -1])
    report = backend.command_hand(np.full(8, 5.0))
    assert set(report.clipped) == set(HAND_JOINT_NAMES)
    assert np.all(hand.writes[-1] == 1.0)


def test_hand_commands_faster_than_90hz_are_deferred_newest_wins():
    backend, _, hand, clock = make_backend()
    backend.command_hand(np.zeros(8))
    assert len(hand.writes) == 1
    r1 = backend.command_hand(np.full(8, 0.1))
    r2 = backend.command_hand(np.full(8, 0.2))
    assert r1.deferred and r2.deferred and len(hand.writes) == 1
    backend.step()  # one control cycle = 1/90 s: the newest pending command goes out
    assert len(hand.writes) == 2 and np.allclose(hand.writes[-1], 0.2)
    assert clock.t == pytest.approx(1 / 90)


def test_bad_command_shape_is_a_clear_error():
    backend, *_ = make_backend()
    with pytest.raises(ConfigError, match="6 finite values"):
        backend.command_arm(np.zeros(5))
    with pytest.raises(ConfigError, match="8 finite values"):
        backend.command_hand(np.full(8, np.nan))


def test_make_safe_policies():
    backend, arm, hand, _ = make_backend()
    backend.make_safe("hold")
    assert arm.stopped and not hand.relaxed and len(hand.writes) == 1
    backend.make_safe("open")
    assert hand.relaxed


def test_dynamixel_units_round_trip_and_leap_zero_at_pi():
    q = np.array([-1.0, 0.0, 0.5, 2.0])
    assert rad_to_ticks(np.zeros(1))[0] == 2048
    np.testing.assert_allclose(ticks_to_rad(rad_to_ticks(q)), q, atol=2 * np.pi / 4096)


class FakeSdk:
    """Records every register write of the LEAP driver."""

    def __init__(self):
        self.registers = {}
        sdk = self

        class Port:
            def __init__(self, name):
                pass

            def openPort(self):
                return True

            def setBaudRate(self, b):
                return True

            def closePort(self):
                pass

        class Packet:
            def __init__(self, version):
                pass

            def _w(self, port, dxl_id, addr, value):
                sdk.registers[(dxl_id, addr)] = value
                return 0, 0

            write1ByteTxRx = write2ByteTxRx = write4ByteTxRx = _w

        class SyncWrite:
            def __init__(self, port, packet, addr, size):
                self.addr, self.params = addr, {}

            def clearParam(self):
                self.params = {}

            def addParam(self, dxl_id, data):
                self.params[dxl_id] = int.from_bytes(bytes(data), "little")
                return True

            def txPacket(self):
                for k, v in self.params.items():
                    sdk.registers[(k, self.addr)] = v
                return 0

        class SyncRead:
            def __init__(self, *a):
                self.ids = []

            def addParam(self, dxl_id):
                self.ids.append(dxl_id)

            def txRxPacket(self):
                return 0

            def getData(self, dxl_id, addr, size):
                return sdk.registers.get((dxl_id, ADDR_GOAL_POSITION), 2048) if addr == 132 else 0

        self.PortHandler, self.PacketHandler = Port, Packet
        self.GroupSyncWrite, self.GroupSyncRead = SyncWrite, SyncRead


def test_leap_driver_sets_zero_integral_gain_and_maps_motor_ids():
    sdk = FakeSdk()
    driver = LeapHandDriver(LeapHandSettings(), sdk=types.SimpleNamespace(**vars(sdk)))
    assert all(sdk.registers[(i, ADDR_POSITION_I_GAIN)] == 0 for i in range(16))
    q = np.linspace(-0.3, 0.3, 8)
    driver.write(q)
    # joint "1" (first in HAND_JOINT_NAMES) is motor 1, joint "12" is motor 12
    assert sdk.registers[(1, ADDR_GOAL_POSITION)] == rad_to_ticks(q[:1])[0]
    assert sdk.registers[(12, ADDR_GOAL_POSITION)] == rad_to_ticks(q[4:5])[0]
    assert sdk.registers[(5, ADDR_GOAL_POSITION)] == 2048  # fixed middle finger held at 0
    pos, _ = driver.read()
    np.testing.assert_allclose(pos, q, atol=2e-3)


def test_hardware_config_errors_name_the_field(tmp_path):
    f = tmp_path / "hw.yaml"
    f.write_text("arm: {}\n")
    with pytest.raises(ConfigError, match="arm.driver is required"):
        HardwareConfig.load(f)
    f.write_text("arm: {driver: 'x:Y'}\nhand: {baud: 1}\n")
    with pytest.raises(ConfigError, match="unknown hand key.*baudrate"):
        HardwareConfig.load(f)
    f.write_text("arm: {driver: 'x:Y'}\nsafe_policy: drop\n")
    with pytest.raises(ConfigError, match="safe_policy"):
        HardwareConfig.load(f)
    with pytest.raises(ConfigError, match="cannot read"):
        HardwareConfig.load(tmp_path / "missing.yaml")


def test_create_without_config_says_what_is_needed(monkeypatch):
    monkeypatch.delenv("ROUTING_HARDWARE_CONFIG", raising=False)
    with pytest.raises(BackendError, match="--hardware-config"):
        create()


def test_hand_kp_from_the_dynamixel_gain_matches_the_model():
    from routing.backend import HAND_KP_NM_PER_RAD

    assert LeapHandSettings().kp_nm_per_rad() == pytest.approx(HAND_KP_NM_PER_RAD, rel=0.01)
    assert LeapHandSettings(kp=400).kp_nm_per_rad() == pytest.approx(HAND_KP_NM_PER_RAD / 2, rel=0.01)
