"""Numbers of docs/fanuc.md, measured against the test suite's J519 emulator (loopback UDP).

Run from the repository root: ``python examples/fanuc_stream_motion_numbers.py``.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

sys.path[:0] = [str(Path(__file__).resolve().parents[1]),
                str(Path(__file__).resolve().parents[1] / "tests")]
import test_fanuc_stream_motion as T  # noqa: E402 - the emulator lives in the tests

from routing.app import compose  # noqa: E402
from routing.hardware.fanuc_stream_motion import FanucStreamMotionArm  # noqa: E402

compose()  # the skills and the project's robot model, as the CLI has them


def arm_for(emu: T.FakeJ519, **options) -> FanucStreamMotionArm:
    return FanucStreamMotionArm(host="127.0.0.1", port=emu.port, connect_timeout_s=0.5, **options)


def main() -> None:
    emu = T.FakeJ519(max_runtime_s=20)
    t0 = time.monotonic()
    arm = arm_for(emu)
    t_start = time.monotonic() - t0
    target = np.radians(T.HOME_DEG + [30, 0, 0, 0, 0, 0])
    t0 = time.monotonic()
    arm.write(target)
    emu.wait(lambda: abs(emu.q[0] - 30) < 0.01, 5)
    t_move = time.monotonic() - t0
    print(f"start-up {t_start * 1e3:.0f} ms; window n = {arm._follower.n}; "
          f"J1 30 deg move (default 30 deg/s cap): {t_move:.2f} s")
    arm.close()
    emu.close()
    print("violations:", emu.violations)

    lat = []
    for _ in range(5):
        emu = T.FakeJ519(silent_after=30)
        arm = arm_for(emu)
        while True:
            try:
                arm.check()
                time.sleep(0.001)
            except Exception:  # noqa: BLE001
                break
        lat.append(time.monotonic() - emu.status_sent[30])
        arm.close()
        emu.close()
    print("silent controller reported after (ms):", [round(x * 1e3) for x in lat])

    for _ in range(3):
        mp = pytest.MonkeyPatch()
        emu = T.FakeJ519(start_deg=T.HOME_DEG + [10.0, -5.0, 5.0, 0.0, 10.0, 0.0])
        res, arm = T._run_tree_on_hardware(mp, Path(tempfile.mkdtemp()), emu, T.TREE_HOME)
        mp.undo()
        print(f"tree {res['status']}: max status gap {arm.max_gap_s * 1e3:.1f} ms, max handling "
              f"delay by time stamp {arm.max_lateness_s * 1e3:.1f} ms, late {arm.late_count} of "
              f"{emu.seq}, final error {np.abs(emu.q - T.HOME_DEG).max():.1e} deg")
        emu.close()


if __name__ == "__main__":
    main()
