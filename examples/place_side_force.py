"""Print PlaceOnFixture's seat-check side force (N, read through kp by
``ArmHandController.hand_force_w``) and its attempts for one ``routing run``.

Usage (the arguments are those of ``routing run``)::

    python examples/place_side_force.py trees/cable_routing.yaml --seed 0 --out /tmp/d --quiet
"""

from __future__ import annotations

import sys

from skills.place import PlaceOnFixture

_seen: list[str] = []
_update = PlaceOnFixture.update


def _logged_update(self):  # type: ignore[no-untyped-def]
    status = _update(self)
    if status.name in ("SUCCESS", "FAILURE"):
        tries = ", ".join(f"{o * 1e3:+.0f} mm: {f:.3f} N" for o, f in self.attempt_log)
        _seen.append(f"{self.name}: {status.name}, side force {self.side_force_n:.3f} N "
                     f"(attempts: {tries})")
    return status


def main(argv: list[str]) -> int:
    from routing.cli import main as cli_main

    PlaceOnFixture.update = _logged_update  # type: ignore[method-assign]
    rc = cli_main(["run", *argv])
    for line in _seen:
        print(line)
    return int(rc or 0)


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
