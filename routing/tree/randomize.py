"""The ``randomize:`` section of tree files: distributions over the episode, and the sampler.

A tree file may describe a *distribution* of episodes instead of one::

    randomize:
      cable.preset: {choice: [usb, rope, tube], p: [0.5, 0.25, 0.25]}
      cable.shape: {choice: [straight, random], p: [0.25, 0.75]}
      cable.max_curvature_1_m: {uniform: [2.0, 5.0]}
      cable.friction: {fraction: [-0.3, 0.3]}            # friction x (1 + u)
      clamp.position_m: {offset: [[-2 cm, 2 cm], [-1 cm, 1 cm]], also: [points.grasp_guess]}
      fixtures.clip_b.yaw_rad: {offset: [-3 deg, 3 deg], also: [directions.clip_b_slot]}
      data.points.grasp_guess: {offset: [[-1 cm, 1 cm], [-1 cm, 1 cm], [0, 0]]}
      sensor.noise_scale: {uniform: [0.7, 1.3]}

Keys are *factors* (:data:`FACTORS`; ``fixtures.NAME.*`` and ``data.GROUP.NAME`` name a
fixture of ``scene:`` or an entry of ``data:``). Each takes one distribution:

- ``choice: [v, ...]`` with optional ``p: [...]`` (>= 0, summing to 1; default uniform);
- ``uniform: [lo, hi]``: the value itself, lo <= hi;
- ``offset: [lo, hi]`` (every component) or ``[[lo, hi], ...]`` (one range per
  component): added to the file's value; ``also: [GROUP.NAME, ...]`` applies the same draw
  to ``data:`` entries: a position offset is added to their first components, a yaw
  offset (rad) rotates them about z of W (directions);
- ``fraction: [lo, hi]``: the material value times (1 + u), e.g. [-0.3, 0.3] = +-30 %.

Bounds may carry units (``"2 cm"``, ``"3 deg"``, ``"30 %"``), converted to the factor's
unit. Sampling is a pure function of (the factor's spec, the episode seed): every factor
draws from its own ``numpy.random.default_rng([seed, crc32(name + spec)])``, so adding or
changing one factor leaves the draws of the others unchanged and ``routing run --seed N``
reproduces episode N of ``routing sweep`` exactly. The sampled values are applied to the
file's YAML (``scene:`` and ``data:``) before it is validated, so a sample that leaves the
table fails like a hand-written scene would, at the factor's line.
"""

from __future__ import annotations

import copy
import json
import math
import re
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from routing.errors import ConfigError, choices
from routing.tree.units import DIMENSIONS
from routing.tree.yamlsafe import Mark, YMap, YNode, YScalar, YSeq

DISTRIBUTIONS = ("choice", "uniform", "offset", "fraction")


@dataclass(frozen=True)
class FactorSpec:
    """What a factor accepts: distributions, unit of its numbers, components (None =
    scalar, -1 = the size of the data entry), where it acts and its valid values."""

    kinds: tuple[str, ...]
    unit: str
    size: int | None
    doc: str
    values: tuple[str, ...] = ()


#: The factors with a fixed name (``fixtures.NAME.*`` and ``data.GROUP.NAME`` come on top).
FACTORS: dict[str, FactorSpec] = {
    "cable.preset": FactorSpec(("choice",), "", None, "DLO preset (routing.scene.DLO_PRESETS)"),
    "cable.shape": FactorSpec(("choice",), "", None, "initial shape: straight or random"),
    "cable.length_m": FactorSpec(("uniform", "choice"), "m", None, "cable length"),
    "cable.max_curvature_1_m": FactorSpec(("uniform", "choice"), "", None,
                                          "peak curvature of a random shape, 1/m"),
    "cable.friction": FactorSpec(("fraction",), "1", None, "friction coefficient x (1 + u)"),
    "cable.mass": FactorSpec(("fraction",), "1", None, "linear density x (1 + u)"),
    "cable.bending_stiffness": FactorSpec(("fraction",), "1", None,
                                          "bending stiffness EI x (1 + u) (via young_pa)"),
    "clamp.position_m": FactorSpec(("offset",), "m", 2, "clamp (x, y) offset in W"),
    "clamp.yaw_rad": FactorSpec(("offset",), "rad", None, "clamp yaw offset"),
    "clamp.height_m": FactorSpec(("offset",), "m", None, "clamp height offset"),
    "sensor.noise_scale": FactorSpec(("uniform", "choice"), "", None,
                                     "GelSight noise amplitude scale (sim backend option "
                                     "tactile_noise_scale)"),
}
_FIXTURE_FIELDS = {
    "position_m": FactorSpec(("offset",), "m", 2, "fixture (x, y) offset in W"),
    "yaw_rad": FactorSpec(("offset",), "rad", None, "fixture yaw offset"),
    "height_m": FactorSpec(("offset",), "m", None, "fixture post height offset"),
}
_DATA_SPEC = FactorSpec(("offset",), "", -1, "offset added to a data: value (SI units)")
#: scene cable keys of the material fractions
_MATERIAL_KEY = {"cable.friction": "friction", "cable.mass": "linear_density_kg_m",
                 "cable.bending_stiffness": "young_pa"}
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
_QTY_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z%][A-Za-z/%]*)?\s*$")


@dataclass
class Factor:
    """One validated factor: ``name``, distribution ``kind`` and its arguments."""

    name: str
    kind: str
    spec: FactorSpec
    mark: Mark
    ranges: list[tuple[float, float]] = field(default_factory=list)  # uniform/offset/fraction
    values: list[Any] = field(default_factory=list)  # choice
    p: list[float] | None = None
    also: list[tuple[str, str, Mark]] = field(default_factory=list)  # (group, name, mark)
    key: str = ""  # canonical text of the spec (seeds this factor's generator)

    def draw(self, seed: int) -> Any:
        """The sampled value for episode ``seed`` (float, list of floats, or a choice)."""
        rng = np.random.default_rng([int(seed), zlib.crc32(self.key.encode("utf-8"))])
        if self.kind == "choice":
            i = int(rng.choice(len(self.values), p=self.p))
            return self.values[i]
        draws = [float(rng.uniform(lo, hi)) if hi > lo else float(lo) for lo, hi in self.ranges]
        return draws if self.spec.size is not None else draws[0]


@dataclass
class Randomization:
    """A validated ``randomize:`` section (see the module docstring)."""

    factors: list[Factor]
    mark: Mark

    def sample(self, seed: int) -> dict[str, Any]:
        """{factor: sampled value} for episode ``seed`` (pure function of the specs and seed)."""
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ConfigError(f"randomize: the episode seed must be an integer >= 0, got {seed!r}")
        return {f.name: f.draw(int(seed)) for f in self.factors}


def _err(mark: Mark, msg: str) -> ConfigError:
    return ConfigError(f"{mark}: {msg}")


def _si(node: YNode, unit: str, what: str) -> float:
    """A bound: a number (in ``unit``) or "VALUE UNIT" converted to ``unit`` (or to SI
    when ``unit`` is "")."""
    v = node.value if isinstance(node, YScalar) else None
    if isinstance(v, bool) or v is None or isinstance(node, (YMap, YSeq)):
        raise _err(node.mark, f"{what}: expected a number, got {node.plain()!r}")
    if isinstance(v, (int, float)):
        x = float(v)
    elif isinstance(v, str):
        m = _QTY_RE.match(v)
        if not m:
            raise _err(node.mark, f"{what}: expected a number or 'VALUE UNIT', got {v!r}")
        x, given = float(m.group(1)), (m.group(2) or "")
        if given and given != unit:
            dims = [d for d, units in DIMENSIONS.items() if given in units]
            if not dims:
                raise _err(node.mark, f"{what}: unknown unit {given!r} in {v!r}")
            units = DIMENSIONS[dims[0]]
            if unit and unit not in units:
                raise _err(node.mark, f"{what}: unit {given!r} is not a unit of the factor's "
                                      f"{unit!r}; accepted: {', '.join(_units_like(unit))}")
            base = units[unit] if unit else 1.0
            x = x * units[given] / base
    else:
        raise _err(node.mark, f"{what}: expected a number, got {v!r}")
    if not math.isfinite(x):
        raise _err(node.mark, f"{what}: expected a finite number, got {v!r}")
    return x


def _units_like(unit: str) -> list[str]:
    for units in DIMENSIONS.values():
        if unit in units:
            return list(units)
    return [unit]


def _range(node: YNode, unit: str, what: str) -> tuple[float, float]:
    if not isinstance(node, YSeq) or len(node.value) != 2:
        raise _err(node.mark, f"{what}: expected a range [lo, hi], got {node.plain()!r}")
    lo = _si(node.value[0], unit, what)
    hi = _si(node.value[1], unit, what)
    if lo > hi:
        raise _err(node.mark, f"{what}: inverted range [{lo:g}, {hi:g}]; write [lo, hi] with "
                              f"lo <= hi")
    return lo, hi


def _factor_spec(name: str, mark: Mark, fixtures: set[str] | None,
                 data: dict[str, Any]) -> FactorSpec:
    if name in FACTORS:
        return FACTORS[name]
    parts = name.split(".")
    if parts[0] == "fixtures" and len(parts) == 3:
        if fixtures is not None and parts[1] not in fixtures:
            raise _err(mark, f"randomize: {name!r}: no fixture {parts[1]!r} in scene.fixtures; "
                             f"{choices(fixtures)}")
        if parts[2] not in _FIXTURE_FIELDS:
            raise _err(mark, f"randomize: {name!r}: unknown fixture field {parts[2]!r}; "
                             f"{choices(_FIXTURE_FIELDS)}")
        return _FIXTURE_FIELDS[parts[2]]
    if parts[0] == "data" and len(parts) == 3:
        _data_value(parts[1], parts[2], mark, data, f"randomize: {name!r}")
        return _DATA_SPEC
    valid = sorted(FACTORS) + ["fixtures.NAME.position_m", "fixtures.NAME.yaw_rad",
                               "fixtures.NAME.height_m", "data.GROUP.NAME"]
    import difflib

    close = difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise _err(mark, f"randomize: unknown factor {name!r}{hint}; {choices(valid)}")


def _data_value(group: str, name: str, mark: Mark, data: dict[str, Any], what: str) -> Any:
    if group not in data or not isinstance(data[group], dict):
        raise _err(mark, f"{what}: no data group {group!r}; {choices(data)}")
    if name not in data[group]:
        raise _err(mark, f"{what}: data.{group} has no {name!r}; {choices(data[group])}")
    v = data[group][name]
    if _is_number(v) or (isinstance(v, list) and v and all(_is_number(x) for x in v)):
        return v
    raise _err(mark, f"{what}: data.{group}.{name} is {v!r}; an offset needs a number or a "
                     f"list of numbers")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def parse_randomize(node: YNode, scene_plain: dict[str, Any] | None,
                    data_plain: dict[str, Any]) -> Randomization:
    """Validate a ``randomize:`` YAML node against the file's scene and data (plain values);
    ConfigError at FILE:LINE:COL of the bad entry."""
    if not isinstance(node, YMap):
        raise _err(node.mark, "'randomize' must be a mapping of factor: {distribution}")
    fixtures: set[Any] | None = None  # the scene's fixture names
    if isinstance(scene_plain, dict):
        fx = scene_plain.get("fixtures") or []
        fixtures = {f.get("name") for f in fx if isinstance(f, dict)}
    factors: list[Factor] = []
    for name, spec_node in node.value.items():
        kmark = node.key_mark(name)
        spec = _factor_spec(name, kmark, fixtures if fixtures is not None else set(), data_plain)
        what = f"randomize.{name}"
        if not isinstance(spec_node, YMap):
            raise _err(spec_node.mark, f"{what}: expected a mapping with one of "
                                       f"{', '.join(spec.kinds)}, got {spec_node.plain()!r}")
        kinds = [k for k in spec_node.value if k in DISTRIBUTIONS]
        extra = [k for k in spec_node.value if k not in DISTRIBUTIONS + ("p", "also")]
        if extra:
            raise _err(spec_node.key_mark(extra[0]), f"{what}: unknown key {extra[0]!r}; "
                                                     f"{choices(DISTRIBUTIONS + ('p', 'also'))}")
        if len(kinds) != 1:
            raise _err(spec_node.mark, f"{what}: give exactly one distribution; valid for "
                                       f"this factor: {', '.join(spec.kinds)}")
        kind = kinds[0]
        if kind not in spec.kinds:
            raise _err(spec_node.key_mark(kind), f"{what}: {kind!r} is not valid for this "
                                                 f"factor; valid: {', '.join(spec.kinds)}")
        f = Factor(name=name, kind=kind, spec=spec, mark=kmark)
        arg = spec_node.value[kind]
        size = spec.size
        if size == -1:
            _, group, key = name.split(".")  # data.GROUP.NAME (the only size -1 spec)
            v = _data_value(group, key, kmark, data_plain, what)
            size = len(v) if isinstance(v, list) else None
            f.spec = FactorSpec(spec.kinds, spec.unit, size, spec.doc)
        if kind == "choice":
            _parse_choice(f, arg, spec_node, name, what)
        else:
            if "p" in spec_node.value:
                raise _err(spec_node.key_mark("p"), f"{what}: 'p' is only for choice")
            if (kind == "offset" and size is not None and isinstance(arg, YSeq) and arg.value
                    and isinstance(arg.value[0], YSeq)):
                if len(arg.value) != size:
                    raise _err(arg.mark, f"{what}: {len(arg.value)} ranges for a value of "
                                         f"{size} components; give {size} or one [lo, hi]")
                f.ranges = [_range(r, spec.unit, what) for r in arg.value]
            else:
                f.ranges = [_range(arg, spec.unit, what)] * (size or 1)
            if kind == "fraction" and f.ranges[0][0] <= -1.0:
                raise _err(arg.mark, f"{what}: fraction {f.ranges[0][0]:g} would make the value "
                                     f"<= 0; valid: lo > -1")
        if "also" in spec_node.value:
            f.also = _parse_also(f, spec_node, data_plain, what)
        f.key = name + "=" + json.dumps(spec_node.plain(), sort_keys=True, default=str)
        factors.append(f)
    return Randomization(factors, node.mark)


def _parse_choice(f: Factor, arg: YNode, spec_node: YMap, name: str, what: str) -> None:
    if not isinstance(arg, YSeq) or not arg.value:
        raise _err(arg.mark, f"{what}: choice needs a non-empty list of values")
    if name == "cable.preset":
        from routing.scene import DLO_PRESETS

        valid: tuple[str, ...] | None = tuple(DLO_PRESETS)
    elif name == "cable.shape":
        from routing.scene import CABLE_SHAPES

        valid = CABLE_SHAPES
    else:
        valid = None
    for item in arg.value:
        if valid is not None:
            if item.value not in valid:
                raise _err(item.mark, f"{what}: {item.plain()!r} is not allowed; {choices(valid)}")
            f.values.append(item.value)
        else:
            f.values.append(_si(item, f.spec.unit, what))
    if "p" in spec_node.value:
        pn = spec_node.value["p"]
        if not isinstance(pn, YSeq) or len(pn.value) != len(f.values):
            raise _err(pn.mark, f"{what}: p must be a list of {len(f.values)} probabilities "
                                f"(one per choice)")
        p = [_si(x, "", what + ".p") for x in pn.value]
        if any(x < 0 for x in p):
            raise _err(pn.mark, f"{what}: probabilities must be >= 0, got {p}")
        if abs(sum(p) - 1.0) > 1e-6:
            raise _err(pn.mark, f"{what}: probabilities sum to {sum(p):g}; they must sum to 1")
        f.p = p


def _parse_also(f: Factor, spec_node: YMap, data_plain: dict[str, Any],
                what: str) -> list[tuple[str, str, Mark]]:
    node = spec_node.value["also"]
    if f.kind != "offset" or f.name.startswith("data."):
        raise _err(spec_node.key_mark("also"), f"{what}: 'also' is only for scene offsets "
                                               f"(clamp.*, fixtures.*)")
    if not isinstance(node, YSeq):
        raise _err(node.mark, f"{what}: also must be a list of data entries GROUP.NAME")
    out = []
    for item in node.value:
        text = item.value if isinstance(item, YScalar) else None
        parts = text.split(".") if isinstance(text, str) else []
        if len(parts) != 2 or not all(_NAME_RE.match(p) for p in parts):
            raise _err(item.mark, f"{what}: also entries are GROUP.NAME of data:, got "
                                  f"{item.plain()!r}")
        v = _data_value(parts[0], parts[1], item.mark, data_plain, what + ".also")
        need = 2 if f.name.endswith((".position_m", ".yaw_rad")) else 3
        if not isinstance(v, list) or len(v) < need:
            raise _err(item.mark, f"{what}: data.{text} must be a list of at least {need} "
                                  f"numbers to take this offset, got {v!r}")
        out.append((parts[0], parts[1], item.mark))
    return out


# ---------------------------------------------------------------------------- applying


def _ynode(value: Any, mark: Mark) -> YNode:
    if isinstance(value, dict):
        return YMap({k: _ynode(v, mark) for k, v in value.items()}, mark,
                    {k: mark for k in value})
    if isinstance(value, (list, tuple)):
        return YSeq([_ynode(v, mark) for v in value], mark)
    if isinstance(value, np.generic):
        value = value.item()
    return YScalar(value, mark)


def apply_sample(doc: YMap, rnd: Randomization, sample: dict[str, Any]) -> tuple[YMap, dict]:
    """A copy of the file's YAML with ``sample`` applied to ``scene:`` and ``data:``; also
    the plain changed values ``{"scene": {...}, "data": {GROUP: {NAME: value}}}``.
    Replaced values carry the mark of their factor, so errors point at ``randomize:``."""
    scene = copy.deepcopy(doc.value["scene"].plain()) if "scene" in doc.value else {}
    data = copy.deepcopy(doc.value["data"].plain()) if "data" in doc.value else {}
    marks: dict[str, Mark] = {}
    changed_data: dict[str, dict[str, Any]] = {}

    def set_data(group: str, name: str, value: Any, mark: Mark) -> None:
        data[group][name] = value
        changed_data.setdefault(group, {})[name] = value
        marks[f"data.{group}.{name}"] = mark

    cable = scene.setdefault("cable", {}) if any(
        f.name.startswith("cable.") for f in rnd.factors) else scene.get("cable", {})
    # the preset first: the material fractions scale the (possibly new) preset's values
    order = sorted(rnd.factors, key=lambda f: f.name != "cable.preset")
    for f in order:
        v = sample[f.name]
        parts = f.name.split(".")
        if f.name in ("cable.preset", "cable.shape", "cable.length_m", "cable.max_curvature_1_m"):
            cable[parts[1]] = v
        elif f.name in _MATERIAL_KEY:
            from routing.scene import DEFAULT_PRESET, DLO_PRESETS

            key = _MATERIAL_KEY[f.name]
            base = cable.get(key)
            if base is None:
                base = getattr(DLO_PRESETS[cable.get("preset", DEFAULT_PRESET)], key)
            cable[key] = float(base) * (1.0 + v)
        elif parts[0] in ("clamp", "fixtures"):
            target = scene.setdefault("clamp", {}) if parts[0] == "clamp" else _fixture(
                scene, parts[1])
            fld = parts[-1]
            if fld == "position_m":
                from routing.scene import ClampConfig

                base = target.get("position_m", list(ClampConfig().position_m))
                target["position_m"] = [float(b) + d for b, d in zip(base, v, strict=True)]
            elif fld == "yaw_rad":
                from routing.scene import ClampConfig

                default = ClampConfig().yaw_rad if parts[0] == "clamp" else 0.0
                target["yaw_rad"] = float(target.get("yaw_rad", default)) + v
            else:
                target["height_m"] = float(target.get("height_m", 0.0)) + v
            for group, name, _ in f.also:
                set_data(group, name, _moved(data[group][name], fld, v), f.mark)
        elif parts[0] == "data":
            base = data[parts[1]][parts[2]]
            if isinstance(base, list):
                set_data(parts[1], parts[2], [float(b) + d for b, d in zip(base, v, strict=True)],
                         f.mark)
            else:
                set_data(parts[1], parts[2], float(base) + v, f.mark)
        # sensor.* only reach the backend (backend_options)
    out = YMap(dict(doc.value), doc.mark, dict(doc.key_marks))
    scene_mark = doc.value["scene"].mark if "scene" in doc.value else rnd.mark
    new_scene = _ynode(scene, scene_mark)
    _restore_marks(new_scene, doc.value.get("scene"), rnd)
    out.value["scene"] = new_scene
    out.key_marks.setdefault("scene", rnd.mark)
    if changed_data:
        dm = doc.value["data"]
        new_data = YMap(dict(dm.value), dm.mark, dict(dm.key_marks))
        for group, entries in changed_data.items():
            gm = dm.value[group]
            g = YMap(dict(gm.value), gm.mark, dict(gm.key_marks))
            for name, value in entries.items():
                g.value[name] = _ynode(value, marks[f"data.{group}.{name}"])
            new_data.value[group] = g
        out.value["data"] = new_data
    return out, {"scene": scene, "data": changed_data}


def _restore_marks(new: YNode, old: YNode | None, rnd: Randomization) -> None:
    """Give unchanged scene values their original marks back (errors at their own lines);
    values changed by a factor keep the mark of the ``randomize:`` section."""
    if old is None:
        _set_marks(new, rnd.mark)
        return
    if isinstance(new, YMap) and isinstance(old, YMap):
        new.mark = old.mark
        for k, v in new.value.items():
            if k in old.value:
                new.key_marks[k] = old.key_mark(k)
                _restore_marks(v, old.value[k], rnd)
            else:
                new.key_marks[k] = rnd.mark
                _set_marks(v, rnd.mark)
    elif isinstance(new, YSeq) and isinstance(old, YSeq) and len(new.value) == len(old.value):
        new.mark = old.mark
        for a, b in zip(new.value, old.value, strict=True):
            _restore_marks(a, b, rnd)
    elif isinstance(new, YScalar) and isinstance(old, YScalar) and new.value == old.value:
        new.mark = old.mark
    else:
        _set_marks(new, rnd.mark)


def _set_marks(node: YNode, mark: Mark) -> None:
    node.mark = mark
    if isinstance(node, YMap):
        node.key_marks = {k: mark for k in node.value}
        for v in node.value.values():
            _set_marks(v, mark)
    elif isinstance(node, YSeq):
        for v in node.value:
            _set_marks(v, mark)


def _fixture(scene: dict[str, Any], name: str) -> dict[str, Any]:
    for f in scene.get("fixtures") or []:
        if isinstance(f, dict) and f.get("name") == name:
            return f
    raise ConfigError(f"randomize: no fixture {name!r}")  # pragma: no cover - validated


def _moved(value: list[float], fld: str, v: Any) -> list[float]:
    out = [float(x) for x in value]
    if fld == "position_m":
        out[0] += v[0]
        out[1] += v[1]
    elif fld == "yaw_rad":
        c, s = math.cos(v), math.sin(v)
        out[0], out[1] = c * out[0] - s * out[1], s * out[0] + c * out[1]
    else:
        out[2] += v
    return out


def _check_scene(rnd: Randomization, scene: dict[str, Any], seed: int) -> None:
    """Validate the sampled scene; an invalid one is reported at the factor that made it."""
    from routing.scene import parse_scene

    by_name = {f.name: f.mark for f in rnd.factors}

    def locate(path: tuple) -> str:
        parts = [str(p) for p in path]
        if parts[:1] == ["fixtures"] and len(parts) >= 2 and parts[1].isdigit():
            fx = (scene.get("fixtures") or [])[int(parts[1])]
            parts = ["fixtures", str(fx.get("name")), *parts[2:]]
        if parts[:1] == ["cable"] and len(parts) >= 2:
            parts = ["cable", {"linear_density_kg_m": "mass", "young_pa": "bending_stiffness"}
                     .get(parts[1], parts[1])]
        for n in range(len(parts), 0, -1):
            name = ".".join(parts[:n])
            hits = [m for k, m in by_name.items() if k == name or k.startswith(name + ".")]
            if hits:
                return f"{hits[0]}: randomize (episode seed {seed})"
        return f"{rnd.mark}: randomize (episode seed {seed})"

    parse_scene(scene, source=str(rnd.mark), locate=locate)


def backend_options(sample: dict[str, Any]) -> dict[str, Any]:
    """Backend options of a sample (``sensor.noise_scale`` -> ``tactile_noise_scale``)."""
    if "sensor.noise_scale" in sample:
        return {"tactile_noise_scale": float(sample["sensor.noise_scale"])}
    return {}


def randomize_document(doc: YMap, seed: int | None, notes: Callable[[str], None] | None = None
                       ) -> tuple[YMap, dict[str, Any] | None]:
    """The loader's hook: validate ``doc``'s ``randomize:`` and, with a ``seed``, return the
    document of episode ``seed`` and the record for result.json
    (``{"seed", "factors", "scene", "data", "backend_options"}``); without a seed the file's
    own (nominal) document and ``{"seed": None, "nominal": True, "distributions"}``."""
    node = doc.value["randomize"]
    scene = doc.value["scene"].plain() if "scene" in doc.value else None
    data = doc.value["data"].plain() if "data" in doc.value else {}
    if not isinstance(data, dict):
        data = {}
    rnd = parse_randomize(node, scene, data)
    if seed is None:
        return doc, {"seed": None, "nominal": True,
                     "distributions": {f.name: f.kind for f in rnd.factors}}
    sample = rnd.sample(seed)
    new_doc, changed = apply_sample(doc, rnd, sample)
    _check_scene(rnd, changed["scene"], int(seed))
    record = {"seed": int(seed), "factors": sample, "scene": changed["scene"],
              "data": changed["data"], "backend_options": backend_options(sample)}
    return new_doc, record


__all__ = ["FACTORS", "DISTRIBUTIONS", "Factor", "Randomization", "parse_randomize",
           "apply_sample", "randomize_document", "backend_options"]
