"""Scene description: the cable (DLO), its clamp, the fixtures and named targets.

Pure data and validation; no MuJoCo here (``sim.world`` turns a :class:`SceneConfig` into
a MuJoCo model). World frame W: robot base at the origin, z up, table top at
``TableConfig.top_z_m``. Lengths in m, angles in rad, masses in kg.

The YAML tree loader calls :func:`parse_scene` on a tree file's ``scene:`` mapping::

    scene:
      cable: {preset: usb, length_m: 1.0, shape: random, seed: 3}
      clamp: {position_m: [0.40, -0.45], yaw_rad: 1.5708}
      fixtures:
        - {name: clip_a, position_m: [0.45, 0.05], yaw_rad: 1.5708}
      targets: {follow_end: [0.40, 0.30, 0.05]}
      directions: {follow: [0, 1, 0]}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from routing.errors import ConfigError, choices

CableShape = Literal["straight", "random"]
CABLE_SHAPES: tuple[str, ...] = ("straight", "random")


@dataclass(frozen=True)
class DLOPreset:
    """Material and geometry of one deformable linear object.

    ``young_pa`` is the *effective* Young's modulus of a solid circular rod of
    ``diameter_m`` with the cable's measured bending stiffness: ``EI = young_pa * pi d^4 / 64``.
    ``friction`` is the sliding friction coefficient of the cable's surface, used for all of
    its contacts (gel pads, table). ``damping_s`` is the Rayleigh damping of the rod's
    elasticity (s). ``justification`` is the one-line source of the numbers.
    """

    name: str
    diameter_m: float
    linear_density_kg_m: float
    young_pa: float
    poisson: float
    friction: float
    damping_s: float = 0.01
    description: str = ""
    justification: str = ""

    @property
    def radius_m(self) -> float:
        """Half the diameter, m."""
        return 0.5 * self.diameter_m

    @property
    def bending_stiffness_nm2(self) -> float:
        """EI of the solid circular section, N m^2."""
        return self.young_pa * math.pi * self.diameter_m**4 / 64.0


#: The five DLOs (paper, Sec. V-C "five different DLOs with different materials and diameters").
DLO_PRESETS: dict[str, DLOPreset] = {
    p.name: p
    for p in (
        DLOPreset(
            name="usb", diameter_m=0.004, linear_density_kg_m=0.020, young_pa=3.0e7,
            poisson=0.40, friction=0.35, damping_s=0.01,
            description="USB 2.0 cable, PVC jacket",
            justification="4 mm USB 2.0 A-B cables weigh 18-22 g/m; EI ~4e-4 N m^2 from a "
                          "20 cm overhang drooping ~10 cm (w L^4 / 8 EI); PVC on gel mu 0.3-0.4",
        ),
        DLOPreset(
            name="power", diameter_m=0.008, linear_density_kg_m=0.080, young_pa=5.0e7,
            poisson=0.40, friction=0.40, damping_s=0.01,
            description="thick power cord (H05VV-F 3x0.75 mm^2), PVC jacket",
            justification="H05VV-F 3G0.75 is 6.4-8 mm and ~75-80 g/m; EI ~1e-2 N m^2: a 20 cm "
                          "overhang droops ~2 cm; PVC jacket mu ~0.4",
        ),
        DLOPreset(
            name="rope", diameter_m=0.003, linear_density_kg_m=0.006, young_pa=2.0e6,
            poisson=0.30, friction=0.50, damping_s=0.02,
            description="thin braided nylon/cotton rope",
            justification="3 mm braided cord weighs 5-7 g/m and is nearly limp (EI ~1e-5 N m^2); "
                          "textile on silicone mu ~0.5",
        ),
        DLOPreset(
            name="wire", diameter_m=0.003, linear_density_kg_m=0.020, young_pa=5.0e9,
            poisson=0.34, friction=0.30, damping_s=0.01,
            description="stiff solid-core insulated copper wire (1.5 mm^2)",
            justification="1.38 mm solid Cu core (E 117 GPa) in a 3 mm PVC sleeve: EI = 0.02 N m^2, "
                          "i.e. E 5 GPa over the 3 mm section; 13 g/m Cu + 6 g/m PVC; PVC mu ~0.3",
        ),
        DLOPreset(
            name="tube", diameter_m=0.006, linear_density_kg_m=0.017, young_pa=1.6e6,
            poisson=0.45, friction=0.80, damping_s=0.02,
            description="soft silicone tube, 6 mm OD / 4 mm ID",
            justification="silicone E ~2 MPa, hollow section I is 0.8x the solid one; "
                          "1.1 g/cm^3 x 15.7 mm^2 = 17 g/m; silicone on silicone mu ~0.8",
        ),
    )
}
DEFAULT_PRESET = "usb"


@dataclass(frozen=True)
class TableConfig:
    """The table: an axis-aligned box whose top is at ``top_z_m``.

    ``center_m`` (x, y) and ``size_m`` (x, y extents) in W, m. Cable and fixtures must lie
    inside the top with ``edge_margin_m`` to spare.
    """

    center_m: tuple[float, float] = (0.35, 0.0)
    size_m: tuple[float, float] = (1.3, 1.6)
    top_z_m: float = 0.0
    thickness_m: float = 0.04
    edge_margin_m: float = 0.02

    def x_range(self) -> tuple[float, float]:
        """Usable x range (m) inside the margin."""
        half = 0.5 * self.size_m[0] - self.edge_margin_m
        return (self.center_m[0] - half, self.center_m[0] + half)

    def y_range(self) -> tuple[float, float]:
        """Usable y range (m) inside the margin."""
        half = 0.5 * self.size_m[1] - self.edge_margin_m
        return (self.center_m[1] - half, self.center_m[1] + half)

    def contains(self, x: float, y: float) -> bool:
        """True when (x, y) (m, W) lies on the usable table top."""
        (x0, x1), (y0, y1) = self.x_range(), self.y_range()
        return x0 <= x <= x1 and y0 <= y <= y1


@dataclass(frozen=True)
class CableConfig:
    """The cable: material (a preset, optionally overridden), length and initial shape.

    ``shape`` "straight" lays the cable along the clamp's yaw; "random" lays a random smooth
    planar curve drawn from ``seed`` (None: the episode seed given to the backend, else 0;
    max curvature ``max_curvature_1_m``, 1/m). The rest
    shape of the rod is its initial shape. ``segment_length_m`` is the target edge length
    of the discretisation (the vertex count is ``round(length_m / segment_length_m) + 1``).
    """

    material: DLOPreset = DLO_PRESETS[DEFAULT_PRESET]
    length_m: float = 1.0
    shape: CableShape = "straight"
    seed: int | None = None
    segment_length_m: float = 0.02
    max_curvature_1_m: float = 6.0

    @property
    def preset(self) -> str:
        """Name of the material preset (or of the custom material)."""
        return self.material.name

    @property
    def n_vertices(self) -> int:
        """Number of flex vertices, including the two clamped ones."""
        return max(3, int(round(self.length_m / self.segment_length_m)) + 1)


@dataclass(frozen=True)
class ClampConfig:
    """Fixture 0: the clamp holding the cable's fixed end (first edge pinned).

    ``position_m`` (x, y) in W of the cable's first vertex, ``yaw_rad`` the direction in
    which the cable leaves the clamp (0 = +x of W). ``height_m`` raises the clamped end
    above the table (m, cable axis above its lying height), so that the cable can be grasped
    beside the clamp; the cable leaves the clamp horizontally and drapes down to the table.
    ``hold_far_end`` clamps the cable's last edge too, where the initial shape puts it (both
    ends fixed, for shape following); the initial shape then stays at ``height_m`` all along.
    ``drape`` says how the cable comes down from a raised clamp: "elastic" (default: the
    cable is straight at rest and bends under its weight, over a length set by its stiffness)
    or "set" (the cable was laid down bent: a stress-free 15 cm drop).
    """

    position_m: tuple[float, float] = (0.40, -0.45)
    yaw_rad: float = math.pi / 2
    name: str = "clamp"
    height_m: float = 0.0
    hold_far_end: bool = False
    drape: str = "elastic"


@dataclass(frozen=True)
class FixtureConfig:
    """A cable clip on the table: a slot along the fixture's x axis.

    ``position_m`` (x, y) in W of the slot centre, ``yaw_rad`` the slot direction
    (0 = +x of W). ``slot_width_m`` defaults (None) to 0.9 x the cable diameter ("lips")
    or 2.5 x ("flaps": the chamber under the flaps). ``height_m`` (m) raises the clip on a
    post (slot bottom at table top + height_m). ``entrance``: "lips" (rigid lips, 0.75 d) or
    "flaps" (a snap-in latch: a lead-in over two spring flaps that open downwards only and
    whose stops hold a seated cable). ``flap_stiffness_nm_rad`` (N m/rad, "flaps" only) is
    the flaps' hinge stiffness; None = sim.fixtures.FLAP_STIFFNESS_NM_RAD (1e-4: ~0.12 N to
    enter); 2e-6 lets a cable resting on the flaps fall in; both hold 1 N pulls.
    """

    name: str
    position_m: tuple[float, float]
    yaw_rad: float = 0.0
    slot_width_m: float | None = None
    height_m: float = 0.0
    entrance: str = "lips"
    flap_stiffness_nm_rad: float | None = None


@dataclass(frozen=True)
class SceneConfig:
    """Everything placed in the world besides the robot.

    ``targets`` are named points (x, y, z) in W, m; ``directions`` named unit vectors in W;
    both are for trees to refer to by name.
    """

    cable: CableConfig = field(default_factory=CableConfig)
    clamp: ClampConfig = field(default_factory=ClampConfig)
    fixtures: tuple[FixtureConfig, ...] = ()
    table: TableConfig = field(default_factory=TableConfig)
    targets: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    directions: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    name: str = "default"

    def fixture(self, name: str) -> FixtureConfig:
        """The fixture called ``name``; ConfigError listing the valid names otherwise."""
        for f in self.fixtures:
            if f.name == name:
                return f
        raise ConfigError(f"unknown fixture {name!r}; {choices(f.name for f in self.fixtures)}")

    def fixture_names(self) -> tuple[str, ...]:
        """Names of the clamp and of all fixtures."""
        return (self.clamp.name,) + tuple(f.name for f in self.fixtures)


# --------------------------------------------------------------------------- parsing

_CABLE_KEYS = ("preset", "length_m", "shape", "seed", "segment_length_m", "max_curvature_1_m",
               "diameter_m", "linear_density_kg_m", "young_pa", "poisson", "friction",
               "damping_s", "name")
_MATERIAL_KEYS = ("diameter_m", "linear_density_kg_m", "young_pa", "poisson", "friction",
                  "damping_s")
_TOP_KEYS = ("cable", "clamp", "fixtures", "table", "targets", "directions", "name")
_CLAMP_KEYS = ("position_m", "yaw_rad", "name", "height_m", "hold_far_end", "drape")
#: How the cable comes down from a raised clamp (ClampConfig.drape).
DRAPE_KINDS = ("elastic", "set")
_FIXTURE_KEYS = ("name", "position_m", "yaw_rad", "slot_width_m", "height_m", "entrance",
                 "flap_stiffness_nm_rad")
#: Entrance styles of a clip (sim.fixtures).
FIXTURE_ENTRANCES = ("flaps", "lips")
_TABLE_KEYS = ("center_m", "size_m", "top_z_m", "thickness_m", "edge_margin_m")

#: Valid ranges (inclusive lower, inclusive upper) of numeric fields; None = unbounded.
_RANGES: dict[str, tuple[float | None, float | None, bool]] = {
    # name: (low, high, low_exclusive)
    "length_m": (0.05, 5.0, False),
    "segment_length_m": (0.004, 0.1, False),
    "max_curvature_1_m": (0.0, 50.0, False),
    "diameter_m": (0.0005, 0.03, False),
    "linear_density_kg_m": (1e-4, 2.0, False),
    "young_pa": (1e4, 2e11, False),
    "poisson": (0.0, 0.499, False),
    "friction": (0.01, 3.0, False),
    "damping_s": (0.0, 0.2, False),
    "slot_width_m": (0.0004, 0.03, False),
    "thickness_m": (0.005, 0.2, False),
    "edge_margin_m": (0.0, 0.2, False),
    "top_z_m": (-1.0, 1.0, False),
    "height_m": (0.0, 0.3, False),
    "flap_stiffness_nm_rad": (1e-7, 1e-3, False),
}


class _Ctx:
    """Formats error messages with the YAML location of a key path when known."""

    def __init__(self, source: str, locate: Callable[[tuple], str] | None):
        self.source = source
        self.locate = locate

    def err(self, path: tuple, msg: str) -> ConfigError:
        where = None
        if self.locate is not None:
            try:
                where = self.locate(path)
            except Exception:  # noqa: BLE001 - a locator failure must not hide the real error
                where = None
        field_name = "scene." + ".".join(str(p) for p in path) if path else "scene"
        prefix = f"{where}: " if where else f"{self.source}: "
        return ConfigError(f"{prefix}{field_name}: {msg}")


def _mapping(ctx: _Ctx, path: tuple, value: Any) -> Mapping:
    if not isinstance(value, Mapping):
        raise ctx.err(path, f"expected a mapping, got {type(value).__name__} {value!r}")
    return value


def _check_keys(ctx: _Ctx, path: tuple, data: Mapping, valid: Sequence[str]) -> None:
    for key in data:
        if key not in valid:
            raise ctx.err(path + (key,), f"unknown key {key!r}; {choices(valid)}")


def _number(ctx: _Ctx, path: tuple, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.err(path, f"expected a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.err(path, f"expected a finite number, got {value!r}")
    key = str(path[-1])
    if key in _RANGES:
        lo, hi, _ = _RANGES[key]
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ctx.err(path, f"{v:g} is out of range; valid: {lo:g} .. {hi:g}")
    return v


def _int(ctx: _Ctx, path: tuple, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ctx.err(path, f"expected an integer, got {type(value).__name__} {value!r}")
    return int(value)


def _name(ctx: _Ctx, path: tuple, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ctx.err(path, f"expected a non-empty name, got {value!r}")
    return value


def _vector(ctx: _Ctx, path: tuple, value: Any, n: int) -> tuple[float, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != n:
        raise ctx.err(path, f"expected a list of {n} numbers, got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ctx.err(path + (i,), f"expected a finite number, got {v!r}")
        out.append(float(v))
    return tuple(out)


def _parse_material(ctx: _Ctx, data: Mapping) -> DLOPreset:
    preset_name = data.get("preset", DEFAULT_PRESET)
    if not isinstance(preset_name, str) or preset_name not in DLO_PRESETS:
        raise ctx.err(("cable", "preset"), f"unknown DLO preset {preset_name!r}; "
                                           f"{choices(DLO_PRESETS)}")
    base = DLO_PRESETS[preset_name]
    overrides: dict[str, Any] = {}
    for key in _MATERIAL_KEYS:
        if key in data:
            overrides[key] = _number(ctx, ("cable", key), data[key])
    if "name" in data:
        overrides["name"] = _name(ctx, ("cable", "name"), data["name"])
    elif overrides:
        overrides["name"] = f"{preset_name}-custom"
    if overrides:
        overrides.setdefault("justification", f"custom values over preset {preset_name!r}")
        return replace(base, **overrides)
    return base


def _parse_cable(ctx: _Ctx, data: Any) -> CableConfig:
    data = _mapping(ctx, ("cable",), data)
    _check_keys(ctx, ("cable",), data, _CABLE_KEYS)
    kwargs: dict[str, Any] = {"material": _parse_material(ctx, data)}
    for key in ("length_m", "segment_length_m", "max_curvature_1_m"):
        if key in data:
            kwargs[key] = _number(ctx, ("cable", key), data[key])
    if "shape" in data:
        shape = data["shape"]
        if shape not in CABLE_SHAPES:
            raise ctx.err(("cable", "shape"), f"unknown shape {shape!r}; {choices(CABLE_SHAPES)}")
        kwargs["shape"] = shape
    if "seed" in data:
        seed = _int(ctx, ("cable", "seed"), data["seed"])
        if seed < 0:
            raise ctx.err(("cable", "seed"), f"{seed} is negative; valid: integers >= 0")
        kwargs["seed"] = seed
    cable = CableConfig(**kwargs)
    if cable.n_vertices > 401:
        raise ctx.err(("cable", "segment_length_m"),
                      f"{cable.n_vertices} vertices are too many; valid: at most 401 "
                      f"(length_m / segment_length_m <= 400)")
    return cable


def _parse_table(ctx: _Ctx, data: Any) -> TableConfig:
    data = _mapping(ctx, ("table",), data)
    _check_keys(ctx, ("table",), data, _TABLE_KEYS)
    kwargs: dict[str, Any] = {}
    if "center_m" in data:
        kwargs["center_m"] = _vector(ctx, ("table", "center_m"), data["center_m"], 2)
    if "size_m" in data:
        size = _vector(ctx, ("table", "size_m"), data["size_m"], 2)
        if min(size) < 0.1 or max(size) > 5.0:
            raise ctx.err(("table", "size_m"), f"{list(size)} is out of range; valid: each "
                                               f"0.1 .. 5 m")
        kwargs["size_m"] = size
    for key in ("top_z_m", "thickness_m", "edge_margin_m"):
        if key in data:
            kwargs[key] = _number(ctx, ("table", key), data[key])
    return TableConfig(**kwargs)


def _check_on_table(ctx: _Ctx, path: tuple, xy: tuple[float, ...], table: TableConfig) -> None:
    if not table.contains(xy[0], xy[1]):
        (x0, x1), (y0, y1) = table.x_range(), table.y_range()
        raise ctx.err(path, f"({xy[0]:g}, {xy[1]:g}) is off the table; valid: x in "
                            f"{x0:g} .. {x1:g}, y in {y0:g} .. {y1:g} m")


def _parse_clamp(ctx: _Ctx, data: Any, table: TableConfig) -> ClampConfig:
    data = _mapping(ctx, ("clamp",), data)
    _check_keys(ctx, ("clamp",), data, _CLAMP_KEYS)
    kwargs: dict[str, Any] = {}
    if "position_m" in data:
        kwargs["position_m"] = _vector(ctx, ("clamp", "position_m"), data["position_m"], 2)
    if "yaw_rad" in data:
        kwargs["yaw_rad"] = _number(ctx, ("clamp", "yaw_rad"), data["yaw_rad"])
    if "name" in data:
        kwargs["name"] = _name(ctx, ("clamp", "name"), data["name"])
    if "height_m" in data:
        kwargs["height_m"] = _number(ctx, ("clamp", "height_m"), data["height_m"])
    if "hold_far_end" in data:
        if not isinstance(data["hold_far_end"], bool):
            raise ctx.err(("clamp", "hold_far_end"), f"expected true or false, got "
                                                     f"{data['hold_far_end']!r}")
        kwargs["hold_far_end"] = data["hold_far_end"]
    if "drape" in data:
        if data["drape"] not in DRAPE_KINDS:
            raise ctx.err(("clamp", "drape"), f"expected one of {', '.join(DRAPE_KINDS)}, got "
                                              f"{data['drape']!r}")
        kwargs["drape"] = data["drape"]
    clamp = ClampConfig(**kwargs)
    _check_on_table(ctx, ("clamp", "position_m"), clamp.position_m, table)
    return clamp


def _parse_fixtures(ctx: _Ctx, data: Any, table: TableConfig, clamp_name: str
                    ) -> tuple[FixtureConfig, ...]:
    if isinstance(data, (str, bytes, Mapping)) or not isinstance(data, Sequence):
        raise ctx.err(("fixtures",), f"expected a list of fixtures, got {data!r}")
    out: list[FixtureConfig] = []
    seen = {clamp_name}
    for i, item in enumerate(data):
        path = ("fixtures", i)
        item = _mapping(ctx, path, item)
        _check_keys(ctx, path, item, _FIXTURE_KEYS)
        for key in ("name", "position_m"):
            if key not in item:
                raise ctx.err(path, f"missing required key {key!r}; required: name, position_m")
        name = _name(ctx, path + ("name",), item["name"])
        if name in seen:
            raise ctx.err(path + ("name",), f"duplicate fixture name {name!r}; names in use: "
                                            f"{', '.join(sorted(seen))}")
        seen.add(name)
        pos = _vector(ctx, path + ("position_m",), item["position_m"], 2)
        _check_on_table(ctx, path + ("position_m",), pos, table)
        yaw = _number(ctx, path + ("yaw_rad",), item.get("yaw_rad", 0.0))
        slot = None
        if item.get("slot_width_m") is not None:
            slot = _number(ctx, path + ("slot_width_m",), item["slot_width_m"])
        height = _number(ctx, path + ("height_m",), item.get("height_m", 0.0))
        entrance = item.get("entrance", "lips")
        if entrance not in FIXTURE_ENTRANCES:
            raise ctx.err(path + ("entrance",), f"unknown clip entrance {entrance!r}; "
                                                f"{choices(FIXTURE_ENTRANCES)}")
        flap_k = None
        if item.get("flap_stiffness_nm_rad") is not None:
            if entrance != "flaps":
                raise ctx.err(path + ("flap_stiffness_nm_rad",),
                              f"only valid with entrance: flaps (this clip has {entrance!r})")
            flap_k = _number(ctx, path + ("flap_stiffness_nm_rad",),
                             item["flap_stiffness_nm_rad"])
        out.append(FixtureConfig(name=name, position_m=(pos[0], pos[1]), yaw_rad=yaw, slot_width_m=slot,
                                 height_m=height, entrance=entrance,
                                 flap_stiffness_nm_rad=flap_k))
    return tuple(out)


def _parse_points(ctx: _Ctx, key: str, data: Any, unit: bool) -> dict[str, tuple]:
    data = _mapping(ctx, (key,), data)
    out: dict[str, tuple] = {}
    for name, value in data.items():
        _name(ctx, (key, name), name)
        vec = _vector(ctx, (key, name), value, 3)
        if unit:
            norm = math.sqrt(sum(v * v for v in vec))
            if norm < 1e-9:
                raise ctx.err((key, name), "a direction must be non-zero; valid: any non-zero "
                                           "[x, y, z] (normalised on load)")
            vec = tuple(v / norm for v in vec)
        out[str(name)] = vec
    return out


def parse_scene(data: Mapping, *, source: str = "<scene>",
                locate: Callable[[tuple], str] | None = None) -> SceneConfig:
    """Validate a ``scene:`` mapping and build a :class:`SceneConfig`.

    ``source`` names the file for messages; ``locate(key_path)`` (from the YAML loader)
    returns "FILE:LINE:COL" of a key path such as ("cable", "preset"). Raises
    :class:`routing.errors.ConfigError` naming the field and the valid range or choices.
    """
    ctx = _Ctx(source, locate)
    if data is None:
        data = {}
    data = _mapping(ctx, (), data)
    _check_keys(ctx, (), data, _TOP_KEYS)
    table = _parse_table(ctx, data["table"]) if "table" in data else TableConfig()
    cable = _parse_cable(ctx, data["cable"]) if "cable" in data else CableConfig()
    clamp = _parse_clamp(ctx, data.get("clamp", {}), table)
    fixtures = _parse_fixtures(ctx, data.get("fixtures", []), table, clamp.name)
    for f in fixtures:
        if f.slot_width_m is not None and f.slot_width_m > 1.2 * cable.material.diameter_m:
            raise ctx.err(("fixtures", fixtures.index(f), "slot_width_m"),
                          f"{f.slot_width_m:g} m would not hold a {cable.material.diameter_m:g} m "
                          f"cable; valid: 0.0004 .. {1.2 * cable.material.diameter_m:g} m")
    targets = _parse_points(ctx, "targets", data.get("targets", {}), unit=False)
    directions = _parse_points(ctx, "directions", data.get("directions", {}), unit=True)
    name = _name(ctx, ("name",), data["name"]) if "name" in data else "default"
    scene = SceneConfig(cable=cable, clamp=clamp, fixtures=fixtures, table=table,
                        targets=targets, directions=directions, name=name)
    validate_scene(scene, ctx=ctx)
    return scene


def validate_scene(scene: SceneConfig, *, ctx: _Ctx | None = None) -> None:
    """Check a programmatically built scene (same rules as :func:`parse_scene`)."""
    ctx = ctx or _Ctx("<scene>", None)
    m = scene.cable.material
    for key in _MATERIAL_KEYS:
        _number(ctx, ("cable", key), getattr(m, key))
    _number(ctx, ("cable", "length_m"), scene.cable.length_m)
    _number(ctx, ("cable", "segment_length_m"), scene.cable.segment_length_m)
    if scene.cable.shape not in CABLE_SHAPES:
        raise ctx.err(("cable", "shape"), f"unknown shape {scene.cable.shape!r}; "
                                          f"{choices(CABLE_SHAPES)}")
    if scene.cable.segment_length_m < 2.5 * m.diameter_m:
        raise ctx.err(("cable", "segment_length_m"),
                      f"{scene.cable.segment_length_m:g} m is too short for a "
                      f"{m.diameter_m:g} m cable (neighbouring capsules would overlap); "
                      f"valid: >= {2.5 * m.diameter_m:g} m")
    _check_on_table(ctx, ("clamp", "position_m"), scene.clamp.position_m, scene.table)
    for i, f in enumerate(scene.fixtures):
        _check_on_table(ctx, ("fixtures", i, "position_m"), f.position_m, scene.table)
    if scene.cable.shape == "straight":
        c = scene.clamp
        end = (c.position_m[0] + scene.cable.length_m * math.cos(c.yaw_rad),
               c.position_m[1] + scene.cable.length_m * math.sin(c.yaw_rad))
        if not scene.table.contains(*end):
            (x0, x1), (y0, y1) = scene.table.x_range(), scene.table.y_range()
            raise ctx.err(("cable", "length_m"),
                          f"a straight {scene.cable.length_m:g} m cable from the clamp at "
                          f"({c.position_m[0]:g}, {c.position_m[1]:g}) with yaw {c.yaw_rad:g} rad "
                          f"ends off the table at ({end[0]:.3f}, {end[1]:.3f}); valid: x in "
                          f"{x0:g} .. {x1:g}, y in {y0:g} .. {y1:g} m")


def default_scene() -> SceneConfig:
    """The default scene: a 1 m USB cable, straight along +y of W from the clamp."""
    return SceneConfig()
