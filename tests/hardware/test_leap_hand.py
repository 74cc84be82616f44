"""The LEAP Hand driver (routing.hardware.leap_hand) with the real dynamixel-sdk against the bus emulator:
registers written at start-up, the per-cycle traffic, retries, the watchdog's faults, the safe
policies, a failed start's undo, the EEPROM configure step and the latency-timer check."""

from __future__ import annotations

import logging
import os
import time

import dxl_emulator
import numpy as np
import pytest

from routing.errors import BackendError
from routing.hardware.leap_hand import (
    ADDR_CURRENT_LIMIT,
    ADDR_GOAL_CURRENT,
    ADDR_GOAL_POSITION,
    ADDR_HARDWARE_ERROR_STATUS,
    ADDR_OPERATING_MODE,
    ADDR_POSITION_D_GAIN,
    ADDR_POSITION_I_GAIN,
    ADDR_POSITION_P_GAIN,
    ADDR_PRESENT_CURRENT,
    ADDR_RETURN_DELAY_TIME,
    ADDR_TORQUE_ENABLE,
    HandFault,
    LeapHandDriver,
    LeapHandSettings,
    check_latency_timer,
    configure_servos,
    rad_to_ticks,
)

IDS = range(16)
PERIOD_S = 1 / 90


def settings(emu, **kw) -> LeapHandSettings:
    """Test settings; the watchdog is lenient (0.2 s) except where a test sets it (a loaded
    machine can stall the emulator or the test for 50 ms)."""
    kw.setdefault("servo_timeout_s", 0.2)
    return LeapHandSettings(port=emu.path, reply_timeout_ms=dxl_emulator.TEST_REPLY_TIMEOUT_MS,
                            startup_reply_timeout_ms=dxl_emulator.TEST_STARTUP_TIMEOUT_MS, **kw)


def run_cycles(driver, n, q=None, period=PERIOD_S):
    """n control cycles at 90 Hz; returns the time of each cycle's start."""
    starts = []
    next_t = time.monotonic()
    for _ in range(n):
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        next_t += period
        starts.append(time.monotonic())
        driver.cycle(q, budget_s=period)
    return starts


def cycle_until_fault(driver, q=None, max_cycles=60) -> tuple[HandFault, float]:
    next_t = time.monotonic()
    for _ in range(max_cycles):
        delay = next_t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        next_t += PERIOD_S
        try:
            driver.cycle(q, budget_s=PERIOD_S)
        except HandFault as fault:
            return fault, time.monotonic()
    raise AssertionError(f"no fault in {max_cycles} cycles")


def fds_on(path: str) -> int:
    """Open file descriptors of this process on ``path``."""
    n = 0
    for fd in os.listdir("/proc/self/fd"):
        try:
            n += os.readlink(f"/proc/self/fd/{fd}") == path
        except OSError:
            pass
    return n


def test_emulator_crc_is_the_protocol_crc():
    import dynamixel_sdk as sdk

    # the ping example of the Protocol 2.0 manual: FF FF FD 00 01 03 00 01 -> CRC 0x4E19
    assert dxl_emulator.crc16(bytes.fromhex("FFFFFD0001030001")) == 0x4E19
    rng = np.random.default_rng(0)
    ph = sdk.PacketHandler(2.0)
    for n in (1, 7, 64):
        data = rng.integers(0, 256, n).tolist()
        assert dxl_emulator.crc16(bytes(data)) == ph.updateCRC(0, data, n)
    # byte stuffing round trip
    body = bytes.fromhex("55 00 FF FF FD 01 FF FF FD")
    assert dxl_emulator.stuff(body) == bytes.fromhex("55 00 FF FF FD FD 01 FF FF FD FD")
    assert dxl_emulator.unstuff(dxl_emulator.stuff(body)) == body


def test_emulator_answers_the_sdk_at_4_mbps_on_a_pty(emu):
    import dynamixel_sdk as sdk

    port = sdk.PortHandler(emu.path)
    assert port.openPort() and port.setBaudRate(4_000_000)
    ph = sdk.PacketHandler(2.0)

    def tried(fn, *args):  # up to 3 tries, as the driver does (the machine may be loaded)
        for _ in range(3):
            out = fn(port, *args)
            if out[-2] == sdk.COMM_SUCCESS:
                return out
        return out

    try:
        model, result, error = tried(ph.ping, 3)
        assert (model, result, error) == (dxl_emulator.MODEL_XC330_M288, sdk.COMM_SUCCESS, 0)
        # EEPROM is locked while the torque is on: access error, as on a real servo
        assert tried(ph.write1ByteTxRx, 3, ADDR_TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)
        result, error = tried(ph.write1ByteTxRx, 3, ADDR_OPERATING_MODE, 5)
        assert "Writing or Reading is not available" in ph.getRxPacketError(error)
        assert tried(ph.read1ByteTxRx, 3, ADDR_OPERATING_MODE)[0] == 3
    finally:
        port.closePort()


def test_start_writes_the_leap_registers_torque_off_first_and_no_eeprom_but_the_mode(emu):
    driver = LeapHandDriver(settings(emu))
    try:
        writes = emu.writes()
        for i in IDS:
            mine = [(a, v) for _, j, a, _, v in writes if j == i]
            assert mine[0] == (ADDR_TORQUE_ENABLE, 0), f"servo {i}: torque off must come first"
            assert mine[-1] == (ADDR_TORQUE_ENABLE, 1), f"servo {i}: torque on must come last"
            side = i in (0, 4, 8)
            # (a write whose reply was lost is retried: the same value may arrive twice)
            assert set(emu.written(ADDR_OPERATING_MODE, i)) == {5}
            assert set(emu.written(ADDR_POSITION_P_GAIN, i)) == {450 if side else 600}
            assert set(emu.written(ADDR_POSITION_I_GAIN, i)) == {0}
            assert set(emu.written(ADDR_POSITION_D_GAIN, i)) == {150 if side else 200}
            assert set(emu.written(ADDR_GOAL_CURRENT, i)) == {350}
            # goal := present position, written before torque-on (nothing jumps)
            assert set(emu.written(ADDR_GOAL_POSITION, i)) == {2048 + 10 * i}
            goal_at = mine.index((ADDR_GOAL_POSITION, 2048 + 10 * i))
            assert goal_at < len(mine) - 1
        eeprom = {a for _, _, a, _, _ in writes if a < 64}
        assert eeprom == {ADDR_OPERATING_MODE}  # never Current Limit (38) or Return Delay (9)
        assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 1 for i in IDS)
        # LEAP angle = URDF angle + pi: servo 1 at tick 2058 reads 10 ticks above URDF zero
        np.testing.assert_allclose(driver.reading.positions_rad[0], 10 * 2 * np.pi / 4096)
    finally:
        driver.relax()
        driver.close()
    n_before = len(emu.writes())
    second = LeapHandDriver(settings(emu))  # the mode is 5 now: the EEPROM is not rewritten
    second.close()
    assert ADDR_OPERATING_MODE not in [a for _, _, a, _, _ in emu.writes()[n_before:]]


def test_every_cycle_is_one_sync_write_116_and_one_sync_read_126_len_10_of_all_16(emu):
    driver = LeapHandDriver(settings(emu, error_poll_hz=1.0))
    try:
        emu.set(1, stop_ticks=int(rad_to_ticks(0.2)))  # an object stops the index servo 1 at 0.2 rad
        q = np.array([0.4, 0.1, 0.3, 0.2, 0.5, 0.6, 0.1, 0.2])
        driver.arm_watchdog()
        run_cycles(driver, 3)  # the first cycle polls the hardware error status (70)
        n0, retries0 = len(emu.log()), driver.stats["retries"]
        run_cycles(driver, 20, q)
        log = [(inst, addr, size, n) for _, inst, _, addr, size, n in emu.log()[n0:]]
        write, read = (0x83, ADDR_GOAL_POSITION, 4, 16), (0x82, ADDR_PRESENT_CURRENT, 10, 16)
        starts = [k for k, p in enumerate(log) if p == write]
        assert len(starts) == 20 and starts[0] == 0
        for k in starts:  # each cycle: the sync write, then the sync read of all 16
            assert log[k + 1] == read
        # anything else is a retry of the servos that did not answer (the machine may be loaded)
        # or the 1 Hz poll of the hardware error status
        extra = [p for k, p in enumerate(log) if k not in starts and k - 1 not in starts]
        retried = [p for p in extra if p[:3] == read[:3]]  # the servos missing (all 16 at worst)
        polls = [p for p in extra if p == (0x82, ADDR_HARDWARE_ERROR_STATUS, 1, 16)]
        assert len(retried) + len(polls) == len(extra), extra
        assert len(retried) == driver.stats["retries"] - retries0 and len(polls) <= 1
        # goals: LEAP angle = URDF angle + pi for the active joints; middle and ring at URDF 0
        motor_ids = (1, 0, 2, 3, 12, 13, 14, 15)
        for k, i in enumerate(motor_ids):
            assert emu.reg(i, ADDR_GOAL_POSITION, 4) == round((q[k] + np.pi) * 4096 / (2 * np.pi))
        for i in range(4, 12):
            assert emu.reg(i, ADDR_GOAL_POSITION, 4) == 2048
        r = driver.reading
        np.testing.assert_allclose(r.positions_rad[1:], q[1:], atol=2e-3)
        assert r.positions_rad[0] == pytest.approx(0.2, abs=2e-3)  # held by the object
        # present current (126) is read: the blocked servo pushes, the free ones do not
        assert r.currents_ma[0] == emu.reg(1, ADDR_PRESENT_CURRENT, 2, signed=True) > 100
        np.testing.assert_allclose(r.currents_ma[1:], 0.0, atol=5.0)
    finally:
        driver.relax()
        driver.close()


def test_hardware_error_status_is_polled_at_the_lower_rate(emu):
    driver = LeapHandDriver(settings(emu, error_poll_hz=10.0))
    try:
        driver.arm_watchdog()
        n0 = len(emu.log())
        starts = run_cycles(driver, 45)  # 0.5 s at 90 Hz
        polls = [t for t, inst, _, addr, size, n in emu.log()[n0:]
                 if (inst, addr, size, n) == (0x82, ADDR_HARDWARE_ERROR_STATUS, 1, 16)]
        expected = (starts[-1] - starts[0]) * 10.0
        assert expected - 1 <= len(polls) <= expected + 2
        assert driver.stats["cycles"] == 45
    finally:
        driver.relax()
        driver.close()


def test_a_lost_reply_is_retried_within_the_cycle_budget(emu):
    driver = LeapHandDriver(settings(emu))
    try:
        driver.arm_watchdog()
        run_cycles(driver, 2)
        emu.set(5, drop_next=1)
        before = dict(driver.stats)
        t_before = time.monotonic()
        driver.cycle(None, budget_s=0.1)  # room for a retry: it gets the reply in this cycle
        assert driver.stats["retries"] >= before["retries"] + 1
        assert driver._last_good[5] > t_before
        emu.set(5, drop_next=1)
        before = dict(driver.stats)
        driver.cycle(None, budget_s=0.001)  # no room: no retry, the reply is lost this cycle
        assert driver.stats["retries"] == before["retries"]
        assert driver.stats["lost_replies"] >= before["lost_replies"] + 1
        run_cycles(driver, 2)  # the next cycles read it: no fault
        assert driver.fault is None
        emu.set(5, drop_next=3)  # more losses than retries (2): lost in this cycle, no fault yet
        before = dict(driver.stats)
        driver.cycle(None, budget_s=0.1)
        assert driver.stats["retries"] == before["retries"] + 2
        assert driver.stats["lost_replies"] >= before["lost_replies"] + 1
        assert driver.fault is None
    finally:
        driver.relax()
        driver.close()


@pytest.mark.parametrize("fault, servo, expect", [
    ("dead", 5, "[TxRxResult] There is no status packet!"),
    ("corrupt_crc", 7, "[TxRxResult] Incorrect status packet!"),
    ("slow_s", 13, "[TxRxResult] There is no status packet!"),  # 0.2 s late
])
def test_watchdog_names_servo_register_and_sdk_text(emu, fault, servo, expect):
    driver = LeapHandDriver(settings(emu, servo_timeout_s=0.05))
    try:
        driver.arm_watchdog()
        run_cycles(driver, 3)
        emu.set(servo, **{fault: 0.2 if fault == "slow_s" else True})
        t_fault = time.monotonic()
        exc, t_trip = cycle_until_fault(driver)
        msg = str(exc)
        assert msg.startswith(f"servo {servo}: no good reply for ")
        assert "watchdog limit 50 ms" in msg
        assert "Present Current..Present Position (126, 10 bytes)" in msg and expect in msg
        assert exc.servo == servo and exc.register == ADDR_PRESENT_CURRENT
        # the last good reply came up to one cycle before the fault; the limit is 50 ms after it
        # (the upper bound leaves room for a loaded machine; the 100 ms end-to-end check is in
        # test_hardware_run.py)
        assert 0.05 - PERIOD_S < t_trip - t_fault < 0.2
        with pytest.raises(HandFault):  # a tripped driver refuses further cycles
            driver.cycle(None, budget_s=0.01)
    finally:
        emu.set(servo, **{fault: 0.0 if fault == "slow_s" else False})
        driver.relax()
        driver.close()


def test_hardware_error_bit_trips_at_once_with_the_status_bits(emu):
    driver = LeapHandDriver(settings(emu, servo_timeout_s=0.05))
    try:
        driver.arm_watchdog()
        run_cycles(driver, 3)
        emu.hardware_error(12, 0x20)  # overload
        exc, _ = cycle_until_fault(driver, max_cycles=2)
        msg = str(exc)
        assert msg.startswith("servo 12: hardware error")
        assert "Hardware Error Status (70) = 0x20 (overload)" in msg
        assert "[RxPacketError] Hardware error occurred" in msg
        assert exc.register == ADDR_HARDWARE_ERROR_STATUS
    finally:
        driver.relax()
        driver.close()


def test_bus_going_silent_trips_the_watchdog(emu):
    driver = LeapHandDriver(settings(emu, servo_timeout_s=0.05))
    try:
        driver.arm_watchdog()
        run_cycles(driver, 3)
        emu.silent_after(0)
        exc, t_trip = cycle_until_fault(driver)
        silent = emu.info()["silent_since"]
        assert "no good reply" in str(exc) and "There is no status packet!" in str(exc)
        assert "also without reply: servo(s)" in str(exc)
        assert 0.05 - PERIOD_S < t_trip - silent < 0.2
    finally:
        driver.close()


@pytest.mark.parametrize("policy", ["hold", "open", "relax"])
def test_safe_policies_try_every_servo_and_name_the_dead_one(emu, policy):
    driver = LeapHandDriver(settings(emu))
    try:
        driver.arm_watchdog()
        q_cmd = np.full(8, 0.5)
        run_cycles(driver, 3, q_cmd)
        emu.set(9, dead=True)
        q_hold = np.full(8, 0.45)  # e.g. the last commanded target, force offset included
        problems = driver.make_safe(policy, q_hold, np.zeros(8))
        assert len(problems) == 1 and problems[0].startswith("servo 9: ")
        assert "There is no status packet!" in problems[0]
        live = [i for i in IDS if i != 9]
        if policy == "relax":
            assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in live)
        else:
            want = {"hold": q_hold, "open": np.zeros(8)}[policy]
            for k, i in enumerate((1, 0, 2, 3, 12, 13, 14, 15)):
                assert emu.reg(i, ADDR_GOAL_POSITION, 4) == rad_to_ticks(want[k])
            assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 1 for i in live)
    finally:
        driver.close()


def test_failed_start_torques_off_what_it_enabled_and_closes_the_port(emu):
    emu.set(5, dies_on_torque_on=True)
    assert fds_on(emu.path) == 1  # the emulator's own end
    with pytest.raises(BackendError) as info:
        LeapHandDriver(settings(emu))
    msg = str(info.value)
    assert msg.startswith("LEAP Hand start failed: servo 5: writing Torque Enable (64) = 1 failed: "
                          "[TxRxResult] There is no status packet!")
    # ids are enabled in the order 1, 0, 2, 3, 12-15, 4, 5: 0-4 and 12-15 were on
    assert "undone: torque off on servo(s) 0-4, 12-15, torque off FAILED on servo(s) 5" in msg
    assert f"port {emu.path} closed" in msg
    assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in IDS)
    assert fds_on(emu.path) == 1


def test_configure_writes_eeprom_with_torque_off_and_dry_run_writes_nothing(emu):
    s = settings(emu, current_limit_ma=550, return_delay_us=0)
    emu.put(3, ADDR_RETURN_DELAY_TIME, 1, 250)  # factory 500 us on one servo
    emu.put(3, ADDR_TORQUE_ENABLE, 1, 1)
    rows = configure_servos(s, dry_run=True)
    assert not emu.writes()
    assert {(r["servo"], r["register"]): r["before"] for r in rows}[(3, "Return Delay Time (9)")] == 250
    rows = configure_servos(s)
    assert all(emu.reg(i, ADDR_CURRENT_LIMIT, 2) == 550 for i in IDS)
    assert all(emu.reg(i, ADDR_RETURN_DELAY_TIME, 1) == 0 for i in IDS)
    assert set(emu.written(ADDR_TORQUE_ENABLE, 3)) == {0}  # torque off first (EEPROM locked when on)
    assert all(r["after"] == r["wanted"] for r in rows) and len(rows) == 32


def test_cli_hardware_configure(emu, capsys):
    from routing.cli import main

    assert main(["hardware", "configure", "--port", "/dev/no-such-port"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("routing: error: LEAP Hand: cannot open /dev/no-such-port: ")
    assert "Traceback" not in err
    assert main(["bench", "hand", "--port", "/dev/no-such-port"]) == 2
    assert "routing: error: LEAP Hand: cannot open /dev/no-such-port" in capsys.readouterr().err

    code = main(["hardware", "configure", "--port", emu.path])
    out = capsys.readouterr().out
    assert code == 0 and "configured 16 servos" in out
    assert "servo  0  Return Delay Time (9)" in out


def test_latency_timer_check_warns_above_1_ms_with_the_fix(tmp_path, caplog):
    sysfs = tmp_path / "sys"
    (sysfs / "ttyUSB0").mkdir(parents=True)
    (sysfs / "ttyUSB0" / "latency_timer").write_text("16\n")
    port = tmp_path / "by-id-leap"
    port.symlink_to(tmp_path / "ttyUSB0")  # /dev/serial/by-id links resolve to the tty
    with caplog.at_level(logging.WARNING, logger="routing.hardware.leap_hand"):
        assert check_latency_timer(str(port), sysfs) == 16
    assert "latency timer of 16 ms" in caplog.text and "echo 1 | sudo tee" in caplog.text
    (sysfs / "ttyUSB0" / "latency_timer").write_text("1\n")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="routing.hardware.leap_hand"):
        assert check_latency_timer(str(port), sysfs) == 1
    assert not caplog.text
    assert check_latency_timer("/dev/pts/77", sysfs) is None


def test_cli_bench_hand_times_the_loop_on_the_bus(emu, tmp_path, capsys):
    from routing.cli import main

    hw = tmp_path / "hw.yaml"  # the hand section alone is enough for the hand tools
    hw.write_text(f"hand: {{port: {emu.path}, reply_timeout_ms: {dxl_emulator.TEST_REPLY_TIMEOUT_MS}, "
                  "servo_timeout_s: 0.2}\n")
    code = main(["bench", "hand", "--hardware-config", str(hw), "--cycles", "30"])
    out = capsys.readouterr().out
    assert f"LEAP Hand bus on {emu.path}: 30 cycles at 90 Hz; write+read median" in out, out
    assert code == 0
    assert all(emu.reg(i, ADDR_TORQUE_ENABLE, 1) == 0 for i in IDS)  # relaxed at the end
