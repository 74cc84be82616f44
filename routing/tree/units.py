"""Units accepted in tree files: a number in the declared unit, or a string "VALUE UNIT".

Every parameter declares its unit (SI, as in the variable names: m, s, rad, N, m/s, ...).
A YAML value may be a plain number (taken in the declared unit) or a string such as
``"30 cm"``, ``"200 ms"`` or ``"90 deg"``, converted to the declared unit. A unit of the
wrong dimension (``"3 s"`` for a length) is an error that lists the accepted units.
"""

from __future__ import annotations

import math
import re

#: dimension -> {unit: factor to the dimension's SI unit}
DIMENSIONS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "time": {"s": 1.0, "ms": 1e-3, "min": 60.0},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "speed": {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    "angular_speed": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "force": {"N": 1.0, "mN": 1e-3},
    "torque": {"N m": 1.0, "N*m": 1.0, "Nm": 1.0},
    "frequency": {"Hz": 1.0, "kHz": 1e3},
    "stiffness": {"N/m": 1.0, "N/mm": 1e3},
    "mass": {"kg": 1.0, "g": 1e-3},
    "ratio": {"1": 1.0, "%": 1e-2},
    "pixel": {"px": 1.0},
    "depth": {"depth": 1.0},
}

_UNIT_TO_DIM: dict[str, str] = {u: d for d, units in DIMENSIONS.items() for u in units}

_VALUE_UNIT = re.compile(
    r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z%][A-Za-z0-9/*%. ]*?)?\s*$")


def known_unit(unit: str) -> bool:
    """True when ``unit`` is in :data:`DIMENSIONS` ("" means no unit)."""
    return unit == "" or unit in _UNIT_TO_DIM


def compatible_units(unit: str) -> list[str]:
    """Units of the same dimension as ``unit`` (empty when unitless)."""
    if not unit:
        return []
    return list(DIMENSIONS[_UNIT_TO_DIM[unit]])


def parse_quantity(text: str, unit: str) -> float | None:
    """Convert ``"VALUE UNIT"`` (or a bare number string) to a float in ``unit``.

    Returns None when ``text`` is not a number-with-unit string at all; raises ValueError
    with the accepted units when the unit is unknown or of another dimension.
    """
    m = _VALUE_UNIT.match(text)
    if not m:
        return None
    number = float(m.group(1))
    given = (m.group(2) or "").strip()
    if not given or given == unit:
        return number
    if not unit:
        raise ValueError(f"unit {given!r} given for a unitless value")
    dim = _UNIT_TO_DIM[unit]
    if given not in DIMENSIONS[dim]:
        raise ValueError(
            f"unit {given!r} is not a unit of {dim.replace('_', ' ')}; accepted: "
            f"{', '.join(DIMENSIONS[dim])}"
        )
    return number * DIMENSIONS[dim][given] / DIMENSIONS[dim][unit]
