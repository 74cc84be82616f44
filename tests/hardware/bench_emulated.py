"""The 90 Hz LEAP Hand loop (one sync write of 116 + one sync read of 126..135 for 16 servos)
timed against the bus emulator, with the factory Return Delay Time (500 us) and after
`routing hardware configure` (0 us). Run from the repository root:

    python tests/hardware/bench_emulated.py [--cycles 900]

On a real hand the same loop is `routing bench hand --port /dev/ttyUSB0` (see docs/hardware.md).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import dxl_emulator  # noqa: E402

from routing.hardware.leap_hand import LeapHandSettings, bench_loop  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=900)
    parser.add_argument("--reply-timeout-ms", type=float, default=dxl_emulator.TEST_REPLY_TIMEOUT_MS,
                        help="per-packet reply timeout (default: the tests' value)")
    args = parser.parse_args()
    for delay_us in (0, 500):
        with dxl_emulator.BusEmulator(return_delay_us=delay_us) as emu:
            s = LeapHandSettings(port=emu.path, reply_timeout_ms=args.reply_timeout_ms,
                                 startup_reply_timeout_ms=dxl_emulator.TEST_STARTUP_TIMEOUT_MS)
            r = bench_loop(s, cycles=args.cycles)
        print(f"return delay {delay_us:3d} us: {r['cycles']} cycles at {r['rate_hz']:g} Hz, write+read "
              f"median {r['median_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms, max {r['max_ms']:.2f} ms "
              f"(host CPU median {r['cpu_median_ms']:.2f} ms); "
              f"{r['late_cycles']} late cycles, {r['retries']} retries, {r['lost_replies']} lost replies"
              + (f"; stopped by the watchdog: {r['fault']}" if r["fault"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
