"""``routing hardware configure`` and ``routing bench hand``: the LEAP Hand's command-line tools.

The servo EEPROM set-up (:func:`routing.hardware.leap_hand.configure_servos`, never done at run
start) and the 90 Hz sync write + read benchmark (:func:`routing.hardware.leap_hand.bench_loop`).
The hand's settings come from the hardware file's ``hand:`` section (docs/hardware.md).
"""

from __future__ import annotations

import os
from dataclasses import fields
from pathlib import Path
from typing import Any

from routing.hardware.backend import HardwareConfig
from routing.hardware.leap_hand import LeapHandSettings, bench_loop, configure_servos


def _settings_from_args(args: Any) -> LeapHandSettings:
    path = args.hardware_config or os.environ.get("ROUTING_HARDWARE_CONFIG")
    if path:
        hand = HardwareConfig.load(Path(path), require_arm=False).hand
    else:
        hand = LeapHandSettings()
    if getattr(args, "port", None):
        hand = LeapHandSettings(**{**{f.name: getattr(hand, f.name) for f in fields(hand)},
                                   "port": args.port})
    return hand


def configure_configure(parser: Any) -> None:
    """Arguments of ``routing hardware configure``."""
    parser.add_argument("--hardware-config", type=Path, default=None,
                        help="hardware file (default: $ROUTING_HARDWARE_CONFIG); its hand: section "
                             "gives port, baudrate, return_delay_us and current_limit_ma")
    parser.add_argument("--port", default=None, help="serial port (overrides the file)")
    parser.add_argument("--dry-run", action="store_true", help="only read and show the registers")


def configure_main(args: Any) -> int:
    """``routing hardware configure``: write the EEPROM registers once (never done at run start)."""
    settings = _settings_from_args(args)
    rows = configure_servos(settings, dry_run=args.dry_run)
    for r in rows:
        mark = "" if r["after"] == r["wanted"] else "   (differs)"
        print(f"servo {r['servo']:2d}  {r['register']:24s} {r['before']:5d} -> {r['after']:5d}{mark}")
    print(f"{'read' if args.dry_run else 'configured'} {len({r['servo'] for r in rows})} servos on "
          f"{settings.port}; torque is off where a register was written")
    return 0 if all(r["after"] == r["wanted"] for r in rows) or args.dry_run else 1


def bench_configure(parser: Any) -> None:
    """Arguments of ``routing bench hand``."""
    parser.add_argument("--hardware-config", type=Path, default=None,
                        help="hardware file (default: $ROUTING_HARDWARE_CONFIG)")
    parser.add_argument("--port", default=None, help="serial port (overrides the file)")
    parser.add_argument("--cycles", type=int, default=900, help="control cycles (default 900 = 10 s)")
    parser.add_argument("--rate", type=float, default=90.0, help="cycle rate, Hz (default 90)")


def bench_main(args: Any) -> int:
    """``routing bench hand``: time the 90 Hz sync write + sync read loop on a real (or emulated) bus."""
    settings = _settings_from_args(args)
    r = bench_loop(settings, cycles=args.cycles, rate_hz=args.rate)
    print(f"LEAP Hand bus on {settings.port}: {r['cycles']} cycles at {r['rate_hz']:g} Hz; "
          f"write+read median {r['median_ms']:.2f} ms, p95 {r['p95_ms']:.2f} ms, max {r['max_ms']:.2f} ms "
          f"(host CPU median {r['cpu_median_ms']:.2f} ms); "
          f"{r['late_cycles']} late cycles, {r['retries']} retries, {r['lost_replies']} lost replies")
    if r["fault"]:
        print(f"stopped by the watchdog: {r['fault']}")
    return 0 if r["fault"] is None else 1
