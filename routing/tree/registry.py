"""Skill registration: typed parameters (with units, defaults, ranges, docs) and ports.

A skill is a py_trees behaviour with typed blackboard ports (``py_trees.ports``) that
declares itself with a :class:`SkillSpec` and registers with :func:`register_skill`::

    from routing.tree.registry import Param, Port, Skill, SkillSpec, register_skill

    @register_skill
    class Follow(Skill):
        SPEC = SkillSpec(
            name="Follow",
            doc="Slide the fingers along the cable for a distance.",
            params=(
                Param("distance_m", "float", unit="m", default=0.3, min=0.0, max=2.0,
                      doc="arc length to follow"),
            ),
            inputs=(Port("grasp_pose", "pose", doc="4x4 pose of the grasp in W"),),
            outputs=(Port("followed_m", "float", unit="m", doc="arc length followed"),),
        )

        def update(self):
            d = self.params["distance_m"]          # converted, range-checked, in SPEC units
            pose = self.get_input("grasp_pose")    # blackboard input port
            self._set_output("followed_m", 0.0)    # blackboard output port
            ...

The runner calls ``setup(backend=...)`` on every node; :class:`Skill` keeps it as
``self.backend`` (a :class:`routing.backend.Backend`). A skill that overrides ``setup``
must call ``super().setup(**kwargs)``. An exception raised in a skill's ``initialise``,
``update`` or ``terminate`` turns into FAILURE of that skill; the error is kept in
``self.error`` and reported by the runner.

:func:`load_skills` imports the registered skill packages (and all their modules) so that
their ``@register_skill`` decorators run; the application layer registers the project's
package (:func:`register_skill_package`).
"""

from __future__ import annotations

import importlib
import json
import math
import pkgutil
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import py_trees
from py_trees.ports import PortInformation, PortsMixin

from routing.errors import ConfigError, choices
from routing.geometry import rpy_to_matrix
from routing.tree.units import compatible_units, known_unit, parse_quantity

#: Parameter/port value kinds.
KINDS: dict[str, str] = {
    "float": "a number (optionally a string with a unit, e.g. '30 cm')",
    "int": "an integer",
    "bool": "true or false",
    "str": "a string",
    "vector": "a list of numbers",
    "pose": "a 4x4 matrix, or {position_m: [x, y, z], rpy_rad: [r, p, y]} / rpy_deg",
    "mapping": "a mapping",
    "any": "any value",
}

_PORT_TYPES: dict[str, Any] = {
    "float": float,
    "int": int,
    "bool": bool,
    "str": str,
    "vector": np.ndarray,
    "pose": np.ndarray,
    "mapping": dict,
    "any": object,
}

#: Kinds only ports take (records that skills pass to each other), by name: (type, text).
PORT_KINDS: dict[str, tuple[type, str]] = {}


def register_port_kind(kind: str, data_type: type, text: str) -> None:
    """Let ports carry ``data_type`` under the kind name ``kind`` (``text`` says what it is).

    For records a skill package passes between its skills (e.g. the held grasp); registering
    the same kind again with the same type is a no-op.
    """
    if not kind.isidentifier() or kind in KINDS:
        raise ConfigError(f"port kind {kind!r}: expected a new identifier (not one of "
                          f"{', '.join(KINDS)})")
    old = PORT_KINDS.get(kind)
    if old is not None and old[0] is not data_type:
        raise ConfigError(f"port kind {kind!r} is registered twice: {old[0].__qualname__} and "
                          f"{data_type.__qualname__}")
    PORT_KINDS[kind] = (data_type, text)


def _cut(value: Any, limit: int = 80) -> str:
    text = repr(value)
    if len(text) <= limit:
        return text
    return f"{text[: limit - 20]}...{text[-8:]} ({len(text)} characters)"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


@dataclass(frozen=True)
class Param:
    """One typed skill parameter.

    ``kind`` is one of :data:`KINDS`; ``unit`` one of :mod:`routing.tree.units` (SI,
    "" for none); ``default`` None means required; ``min``/``max`` are inclusive bounds in
    ``unit`` (for vectors: per element); ``choices`` restricts str/int values; ``length``
    fixes a vector's length. Numbers (float, vector, pose) must be finite. A vector that
    is a direction (``nonzero``; by default: named ``direction``, ``*_direction`` or
    ``*_axis``) must not be the zero vector.
    """

    name: str
    kind: str = "float"
    unit: str = ""
    default: Any = None
    min: float | None = None
    max: float | None = None
    choices: tuple[Any, ...] | None = None
    length: int | None = None
    doc: str = ""
    nonzero: bool | None = None

    @property
    def required(self) -> bool:
        return self.default is None

    @property
    def is_direction(self) -> bool:
        """True when a zero vector is refused (see the class docstring)."""
        if self.nonzero is not None:
            return self.nonzero
        return self.kind == "vector" and (self.name == "direction" or self.name.endswith(
            ("_direction", "_axis")))

    def describe_type(self) -> str:
        text = self.kind
        if self.kind == "vector" and self.length:
            text += f"[{self.length}]"
        if self.unit:
            text += f" [{self.unit}]"
        return text

    def coerce(self, value: Any, where: str) -> Any:
        """Convert ``value`` to this parameter's kind and unit, checking its range.

        ``where`` prefixes error messages (e.g. "tree.yaml:3:5: Follow.distance_m").
        Strings are parsed for non-str kinds (this is how BT.CPP XML attributes arrive).
        """
        def fail(msg: str) -> ConfigError:
            return ConfigError(f"{where}: {msg}")

        kind = self.kind
        if kind == "any":
            return value
        if kind == "str":
            if not isinstance(value, str):
                raise fail(f"expected {KINDS['str']}, got {_cut(value)}")
            out: Any = value
        elif kind == "bool":
            if isinstance(value, str) and value.strip().lower() in ("true", "false"):
                value = value.strip().lower() == "true"
            if not isinstance(value, (bool, np.bool_)):
                raise fail(f"expected {KINDS['bool']}, got {_cut(value)}")
            out = bool(value)
        elif kind == "int":
            if isinstance(value, str):
                try:
                    value = int(value.strip())
                except ValueError:
                    raise fail(f"expected {KINDS['int']}, got {_cut(value)}") from None
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
                raise fail(f"expected {KINDS['int']}, got {_cut(value)}")
            out = int(value)
        elif kind == "float":
            out = self._number(value, fail)
        elif kind == "vector":
            out = self._vector(value, fail)
        elif kind == "pose":
            out = self._pose(value, fail)
        elif kind == "mapping":
            if isinstance(value, str):
                value = self._json(value, fail)
            if not isinstance(value, dict):
                raise fail(f"expected {KINDS['mapping']}, got {_cut(value)}")
            out = value
        else:  # pragma: no cover - checked at registration
            raise fail(f"unknown kind {kind!r}")
        self._check_range(out, fail)
        return out

    def _json(self, text: str, fail: Callable[[str], ConfigError]) -> Any:
        try:
            return json.loads(text)
        except ValueError:
            raise fail(f"expected {KINDS[self.kind]}, got the string {_cut(text)}") from None

    def _number(self, value: Any, fail: Callable[[str], ConfigError]) -> float:
        if isinstance(value, str):
            try:
                q = parse_quantity(value, self.unit)
            except ValueError as exc:
                raise fail(str(exc)) from None
            if q is None:
                unit_hint = f" in {self.unit} (or e.g. '1.5 {self.unit}')" if self.unit else ""
                raise fail(f"expected a number{unit_hint}, got {_cut(value)}")
            out = q
        elif not _is_number(value):
            unit_hint = f" in {self.unit}" if self.unit else ""
            raise fail(f"expected a number{unit_hint}, got {_cut(value)}")
        else:
            out = float(value)
        if not math.isfinite(out):
            raise fail(f"expected a finite number, got {_cut(value)}")
        return out

    def _vector(self, value: Any, fail: Callable[[str], ConfigError]) -> np.ndarray:
        if isinstance(value, str):
            value = self._json(value, fail)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)) or not all(_is_number(v) for v in value):
            raise fail(f"expected {KINDS['vector']}" + (f" in {self.unit}" if self.unit else "")
                       + f", got {_cut(value)}")
        if self.length is not None and len(value) != self.length:
            raise fail(f"expected {self.length} numbers, got {len(value)}")
        arr = np.asarray(value, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise fail(f"expected finite numbers, got {_cut(value)}")
        if self.is_direction and (arr.size == 0 or not np.any(arr != 0.0)):
            raise fail(f"a direction cannot be the zero vector, got {_cut(value)}")
        return arr

    def _pose(self, value: Any, fail: Callable[[str], ConfigError]) -> np.ndarray:
        if isinstance(value, str):
            value = self._json(value, fail)
        if isinstance(value, dict):
            allowed = {"position_m", "rpy_rad", "rpy_deg"}
            extra = set(value) - allowed
            if extra or "position_m" not in value or ("rpy_rad" in value and "rpy_deg" in value):
                raise fail(f"a pose mapping needs position_m and at most one of rpy_rad / rpy_deg; "
                           f"got keys {sorted(value)}")
            pos = value["position_m"]
            rpy = value.get("rpy_rad", value.get("rpy_deg", [0.0, 0.0, 0.0]))
            for label, v in (("position_m", pos), ("rpy", rpy)):
                if not isinstance(v, (list, tuple, np.ndarray)) or len(v) != 3 or not all(
                        _is_number(x) and math.isfinite(x) for x in v):
                    raise fail(f"pose {label} must be 3 finite numbers, got {_cut(v)}")
            rpy_rad = np.asarray(rpy, dtype=float)
            if "rpy_deg" in value:
                rpy_rad = np.deg2rad(rpy_rad)
            pose = np.eye(4)
            pose[:3, :3] = rpy_to_matrix(rpy_rad)
            pose[:3, 3] = np.asarray(pos, dtype=float)
            return pose
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            arr = None
        if arr is None or arr.shape != (4, 4) or not np.all(np.isfinite(arr)):
            raise fail(f"expected {KINDS['pose']} of finite numbers, got {_cut(value)}")
        if not np.allclose(arr[3], [0, 0, 0, 1]) or not np.allclose(
                arr[:3, :3] @ arr[:3, :3].T, np.eye(3), atol=1e-6):
            raise fail("a 4x4 pose needs a rotation block and last row [0, 0, 0, 1]")
        return arr

    def _check_range(self, out: Any, fail: Callable[[str], ConfigError]) -> None:
        if self.choices is not None and out not in self.choices:
            raise fail(f"{out!r} is not allowed; {choices(self.choices)}")
        if self.min is None and self.max is None:
            return
        if self.kind in ("float", "int"):
            values = [out]
        elif self.kind == "vector":
            values = list(out)
        else:
            return
        unit = f" {self.unit}" if self.unit else ""
        for v in values:
            if self.min is not None and v < self.min:
                raise fail(f"{v:g}{unit} is below the minimum {self.min:g}{unit} "
                           f"(range [{self._range_text()}])")
            if self.max is not None and v > self.max:
                raise fail(f"{v:g}{unit} is above the maximum {self.max:g}{unit} "
                           f"(range [{self._range_text()}])")

    def _range_text(self) -> str:
        lo = "-inf" if self.min is None else f"{self.min:g}"
        hi = "inf" if self.max is None else f"{self.max:g}"
        return f"{lo}, {hi}" + (f" {self.unit}" if self.unit else "")


@dataclass(frozen=True)
class Port:
    """One blackboard port of a skill: ``kind`` as for :class:`Param` ("any" for anything)
    or one of :data:`PORT_KINDS`.

    Input ports without a default are required: the tree must connect them to a key that
    something writes. ``default`` is used when an optional input has no data.
    ``default_key``: the absolute blackboard key (without the leading "/") the port is
    connected to when the tree does not map it, shared by the whole tree and its includes
    (e.g. "held_grasp": what one skill leaves held the next one takes).
    """

    name: str
    kind: str = "any"
    unit: str = ""
    doc: str = ""
    required: bool = True
    default: Any = None
    default_key: str = ""

    @property
    def data_type(self) -> Any:
        if self.kind in PORT_KINDS:
            return PORT_KINDS[self.kind][0]
        return _PORT_TYPES[self.kind]

    def info(self) -> PortInformation:
        return PortInformation(data_type=self.data_type, required=self.required,
                               description=self.doc, default_value=self.default)


@dataclass(frozen=True)
class SkillSpec:
    """A skill's declaration: name, one-paragraph doc, parameters and ports."""

    name: str
    doc: str = ""
    params: tuple[Param, ...] = ()
    inputs: tuple[Port, ...] = ()
    outputs: tuple[Port, ...] = ()
    group: str = "skills"
    #: pairs (low, high) of numeric parameters that must satisfy low <= high
    ordered: tuple[tuple[str, str], ...] = ()

    def param(self, name: str) -> Param | None:
        return next((p for p in self.params if p.name == name), None)

    def port(self, name: str) -> Port | None:
        return next((p for p in self.inputs + self.outputs if p.name == name), None)

    def order_error(self, params: dict[str, Any]) -> tuple[str, str, str] | None:
        """(low name, high name, message) of the first ``ordered`` pair that ``params``
        (resolved values) breaks, else None."""
        for lo, hi in self.ordered:
            a, b = params.get(lo), params.get(hi)
            if a is not None and b is not None and a > b:
                return lo, hi, (f"{self.name}.{lo} = {a!r} is above {self.name}.{hi} = {b!r}: "
                                f"expected {lo} <= {hi}")
        return None

    def check(self) -> None:
        """Raise ConfigError when the declaration itself is inconsistent."""
        where = f"skill {self.name!r}"
        if not self.name.isidentifier():
            raise ConfigError(f"{where}: the name must be an identifier")
        names = [p.name for p in self.params] + [p.name for p in self.inputs + self.outputs]
        reserved = {"name", "behaviour_class_name", "child", "children"} & set(names)
        if reserved:
            raise ConfigError(f"{where}: reserved names cannot be params/ports: {sorted(reserved)}")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ConfigError(f"{where}: names used twice among params/ports: {sorted(dup)}")
        for param in self.params:
            if param.kind not in KINDS:
                raise ConfigError(f"{where}: {param.name}: unknown kind {param.kind!r}; "
                                  f"{choices(KINDS)}")
        for port in self.inputs + self.outputs:
            if port.kind not in KINDS and port.kind not in PORT_KINDS:
                raise ConfigError(f"{where}: port {port.name}: unknown kind {port.kind!r}; "
                                  f"{choices([*KINDS, *PORT_KINDS])}")
            if port.default_key and not port.default_key.isidentifier():
                raise ConfigError(f"{where}: port {port.name}: default_key must be a key name "
                                  f"(letters, digits, _), got {port.default_key!r}")
        items: tuple[Param | Port, ...] = (*self.params, *self.inputs, *self.outputs)
        for entry in items:
            if not known_unit(entry.unit):
                from routing.tree.units import DIMENSIONS
                units = [u for d in DIMENSIONS.values() for u in d]
                raise ConfigError(f"{where}: {entry.name}: unknown unit {entry.unit!r}; "
                                  f"{choices(units)}")
        for p in self.params:
            if p.default is not None:
                p.coerce(p.default, f"{where}: default of {p.name}")
        for pair in self.ordered:
            for name in pair:
                q = self.param(name)
                if q is None or q.kind not in ("float", "int"):
                    raise ConfigError(f"{where}: ordered pair {pair}: {name!r} is not a float "
                                      f"or int parameter")
        defaults = {p.name: p.default for p in self.params}
        bad = self.order_error(defaults)
        if bad is not None:
            raise ConfigError(f"{where}: defaults: {bad[2]}")

    def resolve_params(self, given: dict[str, Any], where: str = "") -> dict[str, Any]:
        """Check and convert parameter values; fill defaults. Errors name the parameter."""
        prefix = where or f"skill {self.name}"
        unknown = [k for k in given if self.param(k) is None]
        if unknown:
            raise ConfigError(f"{prefix}: unknown parameter {unknown[0]!r} of skill {self.name}; "
                              f"{choices(p.name for p in self.params)}")
        out: dict[str, Any] = {}
        for p in self.params:
            if p.name in given:
                out[p.name] = p.coerce(given[p.name], f"{prefix}: parameter {p.name}")
            elif p.required:
                raise ConfigError(f"{prefix}: missing parameter {p.name!r} of skill {self.name} "
                                  f"({p.describe_type()}: {p.doc})")
            else:
                out[p.name] = p.coerce(p.default, f"{prefix}: parameter {p.name}")
        bad = self.order_error(out)
        if bad is not None:
            raise ConfigError(f"{prefix}: {bad[2]}")
        return out

    def describe(self) -> str:
        """Multi-line text for ``routing skills NAME``."""
        lines = [f"{self.name}  [{self.group}]", f"  {self.doc}" if self.doc else ""]
        lines.append("  parameters:" if self.params else "  parameters: (none)")
        for p in self.params:
            extra = []
            if p.default is not None:
                extra.append(f"default {p.default!r}")
            else:
                extra.append("required")
            if p.min is not None or p.max is not None:
                extra.append(f"range [{p._range_text()}]")
            if p.choices:
                extra.append("one of " + ", ".join(map(str, p.choices)))
            if p.unit:
                extra.append("units " + ", ".join(compatible_units(p.unit)))
            lines.append(f"    {p.name}: {p.describe_type()}  ({'; '.join(extra)})  {p.doc}")
        for lo, hi in self.ordered:
            lines.append(f"  constraint: {lo} <= {hi}")
        for label, ports in (("inputs", self.inputs), ("outputs", self.outputs)):
            lines.append(f"  {label}:" if ports else f"  {label}: (none)")
            for port in ports:
                req = "required" if (port.required and port.default is None and label == "inputs") \
                    else "optional"
                unit = f" [{port.unit}]" if port.unit else ""
                key = f"; key {{{port.default_key}}} unless mapped" if port.default_key else ""
                lines.append(f"    {port.name}: {port.kind}{unit}  ({req}{key})  {port.doc}")
        return "\n".join(line for line in lines if line != "")


class Skill(PortsMixin, py_trees.behaviour.Behaviour):
    """Base class of registered skills: a py_trees behaviour with typed ports and params.

    ``self.params`` holds the converted parameters (SPEC units), ``self.backend`` the
    :class:`routing.backend.Backend` after setup, ``self.error`` the last exception text.
    """

    SPEC: ClassVar[SkillSpec]
    INPUT_PORTS: ClassVar[dict[str, PortInformation]] = {}  # type: ignore[misc]
    OUTPUT_PORTS: ClassVar[dict[str, PortInformation]] = {}  # type: ignore[misc]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        spec = cls.__dict__.get("SPEC")
        if spec is not None:
            cls.INPUT_PORTS = {p.name: p.info() for p in spec.inputs}
            cls.OUTPUT_PORTS = {p.name: p.info() for p in spec.outputs}
        kwargs.setdefault("register", False)
        super().__init_subclass__(**kwargs)

    def __init__(self, name: str | None = None, behaviour_class_name: str | None = None,
                 **params: Any) -> None:
        spec = type(self).SPEC
        super().__init__(name=name or spec.name,
                         behaviour_class_name=behaviour_class_name or spec.name)
        self.params: dict[str, Any] = spec.resolve_params(params, f"skill {spec.name} ({name})")
        self.backend: Any = None
        self.error: str | None = None
        self.error_traceback: str | None = None

    def setup(self, **kwargs: Any) -> None:
        """Keep ``kwargs['backend']`` as ``self.backend``."""
        self.backend = kwargs.get("backend")

    def tick(self):  # noqa: D102 - documented in the class
        try:
            yield from super().tick()
        except Exception as exc:  # noqa: BLE001 - an exception in a node is its FAILURE
            self._record(exc)
            self.stop(py_trees.common.Status.FAILURE)
            self.status = py_trees.common.Status.FAILURE
            yield self

    def stop(self, new_status: py_trees.common.Status) -> None:
        """py_trees' stop(); an exception in ``terminate()`` is recorded, not raised."""
        try:
            super().stop(new_status)
        except Exception as exc:  # noqa: BLE001
            self._record(exc, during="terminate()")
            self.status = new_status

    def _record(self, exc: Exception, during: str = "") -> None:
        text = f"{type(exc).__name__}: {exc}"
        if during:
            text = f"{during} raised {text}"
        self.error = text if self.error is None else f"{self.error}; {text}"
        self.error_traceback = traceback.format_exc()
        self.feedback_message = self.error


_SKILLS: dict[str, type[Skill]] = {}


def register_skill(cls: type[Skill]) -> type[Skill]:
    """Class decorator: register a :class:`Skill` subclass under ``cls.SPEC.name``."""
    if not (isinstance(cls, type) and issubclass(cls, Skill)):
        raise ConfigError(f"register_skill: {cls!r} is not a subclass of routing.tree.registry.Skill")
    spec = cls.__dict__.get("SPEC")
    if not isinstance(spec, SkillSpec):
        raise ConfigError(f"register_skill: {cls.__qualname__} has no SPEC = SkillSpec(...)")
    spec.check()
    existing = _SKILLS.get(spec.name)
    if existing is not None and existing is not cls and (
            existing.__module__, existing.__qualname__) != (cls.__module__, cls.__qualname__):
        raise ConfigError(f"skill name {spec.name!r} is registered twice: "
                          f"{existing.__module__}.{existing.__qualname__} and "
                          f"{cls.__module__}.{cls.__qualname__}")
    _SKILLS[spec.name] = cls
    return cls


def unregister_skill(name: str) -> None:
    """Remove a skill from the registry (tests)."""
    _SKILLS.pop(name, None)


def registered_skills(group: str | None = None) -> dict[str, type[Skill]]:
    """Registered skills by name (optionally only one group), sorted by name."""
    return {n: c for n, c in sorted(_SKILLS.items()) if group is None or c.SPEC.group == group}


def get_skill(name: str) -> type[Skill] | None:
    return _SKILLS.get(name)


_LOADED: set[str] = set()

#: Packages whose modules :func:`load_skills` imports; the application layer registers the
#: project's skill package (``routing.app.compose``).
SKILL_PACKAGES: list[str] = []

def register_skill_package(package: str) -> None:
    """Add ``package`` to the packages :func:`load_skills` imports (once)."""
    if package not in SKILL_PACKAGES:
        SKILL_PACKAGES.append(package)


def _import_package(package: str) -> None:
    if package in _LOADED:
        return
    try:
        pkg = importlib.import_module(package)
    except ModuleNotFoundError:
        pkg = None
    if pkg is not None and hasattr(pkg, "__path__"):
        for info in pkgutil.walk_packages(pkg.__path__, prefix=f"{package}."):
            try:
                importlib.import_module(info.name)
            except Exception as exc:  # noqa: BLE001 - report which skill module is broken
                raise ConfigError(f"could not import skill module {info.name}: "
                                  f"{type(exc).__name__}: {exc}") from exc
    _LOADED.add(package)


def load_skills(package: str | None = None, extra_modules: Iterable[str] = ()) -> dict[str, type[Skill]]:
    """Import the skill packages and their modules so they register; return the registry.

    ``package`` None: every package of :data:`SKILL_PACKAGES` (registered by the application
    layer). ``extra_modules`` are imported too.
    """
    for pkg in ([package] if package is not None else list(SKILL_PACKAGES)):
        _import_package(pkg)
    for module in extra_modules:
        importlib.import_module(module)
    return registered_skills()
