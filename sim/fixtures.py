"""Cable clips (fixtures), the clamp and the table as MJCF, plus the "seated" test.

A clip is a static body at (x, y) on the table with yaw ``yaw_rad``; its slot runs along
the clip's x axis. Two walls leave a slot of ``slot_width_m`` (default 0.9 x the cable
diameter, so the cable is squeezed) and two lips at the top narrow the entrance to
0.75 x the diameter: a cable pressed down through the lips is trapped below them. Clip
geoms have contact priority 2 (above the cable's 1), so their friction (rubber insert,
mu 1.0) and their stiffer solref/solimp apply to cable-clip contacts.

A clip with ``entrance: flaps`` is a snap-in latch instead: a chamber 2.5 d wide under two
1 mm spring flaps hinged just inside the walls, tips 0.1 d apart, with 45 deg lead-in
plates above. Pushed from above the flaps swing down (the cable passes with ~0.12 N) and
fold flat along the walls; from below they rest on their joint stops, which hold a seated
cable (docs/scene.md: every ramped pull up to 5 N upwards). ``height_m`` puts a clip on a
post.

Clip frame F: origin at the slot centre on the slot bottom (table top + height_m), x along
the slot, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from routing.scene import FixtureConfig, SceneConfig

CLIP_LENGTH_M = 0.016
CLIP_WALL_M = 0.005
CLIP_FRICTION = 1.0
CLIP_SOLREF: tuple[float, float] = (0.004, 1.0)
CLIP_SOLIMP: tuple[float, float, float] = (0.995, 0.999, 0.0005)
CLIP_PRIORITY = 2
#: Slot width over cable diameter when a fixture does not give slot_width_m.
DEFAULT_SLOT_RATIO = 0.9
#: Entrance (between the lips) over cable diameter.
LIP_RATIO = 0.75
TABLE_FRICTION = 0.5
#: Flap clips (a snap-in latch): chamber width / d (default slot_width_m), entrance between
#: the closed flaps / d, top of the lead-in / d, flap thickness (m), hinge stiffness (N m/rad)
#: and preload angle (rad).
FLAP_SLOT_RATIO = 2.5
#: Length (m) of a flap clip along its slot: longer than a cable edge (2 cm), so that a
#: cable vertex always lies inside and the rod can bend at the clip's ends.
FLAP_CLIP_LENGTH_M = 0.024
FLAP_ENTRANCE_RATIO = 0.1
FUNNEL_TOP_RATIO = 4.0
FLAP_THICKNESS_M = 0.001
FLAP_STIFFNESS_NM_RAD = 1e-4
#: (FLAP_PRELOAD_RAD) The hinge springs are wound this far past closed: the closing torque is
#: k x 3.0 .. 4.6 rad over the range, so the flaps (2e-6 kg m^2) snap shut behind a passing
#: cable in ~0.2 s; with 0.5 rad they took ~1 s and a seated tube was lifted out between
#: the still open flaps (docs/scene.md).
FLAP_PRELOAD_RAD = 3.0
#: Closed angle of the flaps (rad, down from horizontal): the closed flaps form a shallow V
#: that centres a pressed cable on the entrance (flat flaps let an off-centre cable rest on
#: one flap).
FLAP_CLOSED_RAD = 0.0
#: Hinge range (deg, down positive): the stop at 0 is what holds a seated cable in. The MJCF
#: gets radians (the scene's and the robot's ``<compiler angle="radian"/>``).
FLAP_RANGE_DEG: tuple[float, float] = (0.0, 90.0)
#: Friction of the flaps (smooth plastic: the cable slides over them into the clip).
FLAP_FRICTION = 0.3
#: Rotor inertia of a flap hinge (kg m^2) and its damping ratio. The inertia sets how hard
#: the hinge's joint-limit stop is (MuJoCo's soft constraints scale with the effective mass):
#: with 2e-8 a 1 N pull pushed the flaps up through their stop; 2e-6 holds it.
FLAP_ARMATURE_KG_M2 = 2e-6
FLAP_DAMPING_RATIO = 1.0
#: solref / solimp of the flaps' hinge stops (both ends of the 0 .. 90 deg range).
FLAP_SOLREFLIMIT: tuple[float, float] = (0.005, 1.0)
FLAP_SOLIMPLIMIT: tuple[float, float, float] = (0.99, 0.999, 0.001)
#: Gap (m) between a flap and the wall it hangs along when open, and between a seated
#: cable and the lowest point the flaps sweep.
FLAP_GAP_M = 2e-4
FLAP_CLEARANCE_M = 2e-4
#: Depth (m) of a flap clip's walls below its floor.
FLAP_WALL_FOOT_M = 0.004


def _flap_hinge(slot_width_m: float, entrance_m: float) -> tuple[float, float]:
    """(y of the hinge line in F, flap length) (m) of a flap clip: the hinge sits just inside
    the wall, so an open flap hangs flat along the wall, out of the chamber."""
    y_h = 0.5 * slot_width_m - 0.5 * FLAP_THICKNESS_M - FLAP_GAP_M
    return y_h, (y_h - 0.5 * entrance_m) / math.cos(FLAP_CLOSED_RAD)


def flap_hinge_height_m(slot_width_m: float, entrance_m: float, diameter_m: float) -> float:
    """Height (m, F) of a flap clip's hinges: the flaps sweep clear of a seated cable lying
    anywhere on the chamber floor (also against a wall), so they always snap closed over it."""
    y_h, flap_l = _flap_hinge(slot_width_m, entrance_m)
    r = 0.5 * diameter_m
    dy = max(y_h - (0.5 * slot_width_m - r), 0.0)      # cable against the wall: nearest
    reach = flap_l + r + 0.5 * FLAP_THICKNESS_M + FLAP_CLEARANCE_M
    return r + math.sqrt(max(reach ** 2 - dy ** 2, 0.0))


def flap_damping_nms_rad(stiffness_nm_rad: float) -> float:
    """Hinge damping (N m s/rad) giving FLAP_DAMPING_RATIO at ``stiffness_nm_rad``."""
    return 2.0 * FLAP_DAMPING_RATIO * math.sqrt(stiffness_nm_rad * FLAP_ARMATURE_KG_M2)


@dataclass(frozen=True)
class ClipGeometry:
    """Dimensions (m) of one clip, in its frame F."""

    name: str
    position_m: tuple[float, float]
    yaw_rad: float
    top_z_m: float
    slot_width_m: float
    entrance_m: float
    lip_bottom_m: float
    wall_top_m: float
    length_m: float = CLIP_LENGTH_M
    entrance_style: str = "lips"
    height_m: float = 0.0
    diameter_m: float = 0.0
    flap_stiffness_nm_rad: float = FLAP_STIFFNESS_NM_RAD

    def to_frame(self, points_w: np.ndarray) -> np.ndarray:
        """(N, 3) world points (m) expressed in the clip frame F."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        d = np.asarray(points_w, dtype=float) - [self.position_m[0], self.position_m[1],
                                                 self.top_z_m]
        return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])


def clip_geometry(fixture: FixtureConfig, scene: SceneConfig) -> ClipGeometry:
    """The clip dimensions for ``fixture`` sized to the scene's cable."""
    dia = scene.cable.material.diameter_m
    base = scene.table.top_z_m + fixture.height_m
    if fixture.entrance == "flaps":
        slot = (fixture.slot_width_m if fixture.slot_width_m is not None
                else FLAP_SLOT_RATIO * dia)
        entrance = FLAP_ENTRANCE_RATIO * dia
        hinge = flap_hinge_height_m(slot, entrance, dia)
        return ClipGeometry(name=fixture.name, position_m=fixture.position_m,
                            yaw_rad=fixture.yaw_rad, top_z_m=base, slot_width_m=slot,
                            entrance_m=entrance, lip_bottom_m=hinge, length_m=FLAP_CLIP_LENGTH_M,
                            wall_top_m=hinge + 0.5 * FLAP_THICKNESS_M, entrance_style="flaps",
                            height_m=fixture.height_m, diameter_m=dia,
                            flap_stiffness_nm_rad=(FLAP_STIFFNESS_NM_RAD
                                                   if fixture.flap_stiffness_nm_rad is None
                                                   else fixture.flap_stiffness_nm_rad))
    slot = fixture.slot_width_m if fixture.slot_width_m is not None else DEFAULT_SLOT_RATIO * dia
    entrance = min(LIP_RATIO * dia, 0.85 * slot)
    return ClipGeometry(name=fixture.name, position_m=fixture.position_m, yaw_rad=fixture.yaw_rad,
                        top_z_m=base, slot_width_m=slot, entrance_m=entrance,
                        lip_bottom_m=1.02 * dia, wall_top_m=1.02 * dia + max(0.3 * dia, 0.0008),
                        height_m=fixture.height_m, diameter_m=dia)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def clip_xml(geom: ClipGeometry) -> str:
    """MJCF ``<body>`` of one clip (static)."""
    half_l = 0.5 * geom.length_m
    wall_y = 0.5 * geom.slot_width_m + 0.5 * CLIP_WALL_M
    wall_hz = 0.5 * geom.wall_top_m
    lip_hz = 0.5 * (geom.wall_top_m - geom.lip_bottom_m)
    lip_depth = 0.5 * (geom.slot_width_m - geom.entrance_m)
    lip_y = 0.5 * geom.slot_width_m - 0.5 * lip_depth
    lip_z = geom.lip_bottom_m + lip_hz
    quat = (math.cos(0.5 * geom.yaw_rad), 0.0, 0.0, math.sin(0.5 * geom.yaw_rad))
    cls = 'class="clip"'
    parts = [f'<body name="fixture_{geom.name}" pos="{_fmt([*geom.position_m, geom.top_z_m])}" '
             f'quat="{_fmt(quat)}">',
             f'  <site name="fixture_{geom.name}" size="0.002" rgba="0 1 0 0.5"/>']
    if geom.height_m > 0:
        half_w = 0.5 * geom.slot_width_m + CLIP_WALL_M + 2 * FLAP_THICKNESS_M
        parts.append(f'  <geom name="fixture_{geom.name}_post" {cls} type="box" '
                     f'size="{_fmt([half_l, half_w, 0.5 * geom.height_m])}" '
                     f'pos="{_fmt([0, 0, -0.5 * geom.height_m])}"/>')
    if geom.entrance_style == "flaps":
        parts.extend(_flap_parts(geom, cls))
        parts.append("</body>")
        return "\n    ".join(parts)
    for side, sign in (("l", 1.0), ("r", -1.0)):
        parts.append(f'  <geom name="fixture_{geom.name}_wall_{side}" {cls} type="box" '
                     f'size="{_fmt([half_l, 0.5 * CLIP_WALL_M, wall_hz])}" '
                     f'pos="{_fmt([0, sign * wall_y, wall_hz])}"/>')
        if lip_depth > 0:
            parts.append(f'  <geom name="fixture_{geom.name}_lip_{side}" {cls} type="box" '
                         f'size="{_fmt([half_l, 0.5 * lip_depth, lip_hz])}" '
                         f'pos="{_fmt([0, sign * lip_y, lip_z])}"/>')
    parts.append("</body>")
    return "\n    ".join(parts)


def _flap_parts(geom: ClipGeometry, cls: str) -> list[str]:
    """Walls, 45 deg lead-in plates and two hinged spring flaps of a flap clip (frame F)."""
    half_l = 0.5 * geom.length_m
    t = FLAP_THICKNESS_M
    wp = 0.5 * geom.slot_width_m                 # inner face of the walls
    y_h, flap_l = _flap_hinge(geom.slot_width_m, geom.entrance_m)
    z_h = geom.lip_bottom_m
    top = 0.5 * FUNNEL_TOP_RATIO * geom.diameter_m
    h_f = max(top - wp, 0.001)
    slope = math.sqrt(2.0) * h_f
    th = 0.001
    out = []
    for side, sign in (("l", 1.0), ("r", -1.0)):
        # the walls reach FLAP_WALL_FOOT_M below the floor (into the post / table): a cable
        # pushed against a wall's bottom edge was squeezed under it into the soft table contact
        wall_hz = 0.5 * (geom.wall_top_m + FLAP_WALL_FOOT_M)
        out.append(f'  <geom name="fixture_{geom.name}_wall_{side}" {cls} type="box" '
                   f'size="{_fmt([half_l, 0.5 * CLIP_WALL_M, wall_hz])}" '
                   f'pos="{_fmt([0, sign * (wp + 0.5 * CLIP_WALL_M), geom.wall_top_m - wall_hz])}"/>')
        a = sign * math.pi / 4   # plate's y axis along (0, sign, 1)/sqrt(2)
        n = np.array([0.0, -math.sin(a), math.cos(a)])   # plate normal into the funnel
        # the plate starts 0.3 mm above the wall top, clear of the flap's swept region
        c = (np.array([0.0, sign * (wp + 0.5 * h_f), geom.wall_top_m + 0.0003 + 0.5 * h_f])
             - 0.5 * th * n)
        q = (math.cos(0.5 * a), math.sin(0.5 * a), 0.0, 0.0)
        out.append(f'  <geom name="fixture_{geom.name}_lead_{side}" {cls} type="box" '
                   f'size="{_fmt([half_l, 0.5 * slope, 0.5 * th])}" '
                   f'pos="{_fmt(c)}" quat="{_fmt(q)}"/>')
        # the body is turned down by the closed angle: joint 0 = closed, on its stop
        qc = (math.cos(0.5 * FLAP_CLOSED_RAD), sign * math.sin(0.5 * FLAP_CLOSED_RAD), 0.0, 0.0)
        out.append(f'  <body name="fixture_{geom.name}_flap_{side}" '
                   f'pos="{_fmt([0, sign * y_h, z_h])}" quat="{_fmt(qc)}">')
        out.append(f'    <joint name="fixture_{geom.name}_flap_{side}" type="hinge" '
                   f'axis="{_fmt([sign, 0, 0])}" limited="true" '
                   f'range="{math.radians(FLAP_RANGE_DEG[0]):.9g} '
                   f'{math.radians(FLAP_RANGE_DEG[1]) - FLAP_CLOSED_RAD:.9g}" '
                   f'stiffness="{geom.flap_stiffness_nm_rad:g}" '
                   f'springref="{-FLAP_PRELOAD_RAD:.6g}" '
                   f'damping="{flap_damping_nms_rad(geom.flap_stiffness_nm_rad):.6g}" '
                   f'armature="{FLAP_ARMATURE_KG_M2:g}" solreflimit="{_fmt(FLAP_SOLREFLIMIT)}" '
                   f'solimplimit="{_fmt(FLAP_SOLIMPLIMIT)}"/>')
        out.append(f'    <geom name="fixture_{geom.name}_flap_{side}" {cls} type="box" '
                   f'size="{_fmt([half_l, 0.5 * flap_l, 0.5 * t])}" '
                   f'pos="{_fmt([0, -sign * 0.5 * flap_l, 0])}" friction="{FLAP_FRICTION:g} 0.005 0.0001" '
                   f'rgba=".9 .5 .2 1"/>')
        out.append('  </body>')
    return out


def seated(geom: ClipGeometry, cable_w: np.ndarray, radius_m: float) -> bool:
    """True when the cable axis passes through the clip's slot below the lips.

    Samples the polyline ``cable_w`` (N, 3) at 1 mm and tests, in the clip frame, for a
    sample with |x| <= length/2, |y| <= slot/2 and z below the lips (axis <= lip bottom -
    r/2) or, for flap clips, the whole cross-section below the closed flaps (<= hinge - r).
    """
    pts = _densify(cable_w, 0.001)
    f = geom.to_frame(pts)
    # flaps: the whole cross-section below the closed flaps (they swing over it)
    below = geom.lip_bottom_m - (radius_m if geom.entrance_style == "flaps" else 0.5 * radius_m)
    inside = ((np.abs(f[:, 0]) <= 0.5 * geom.length_m)
              & (np.abs(f[:, 1]) <= 0.5 * geom.slot_width_m)
              & (f[:, 2] <= below)
              & (f[:, 2] >= -radius_m))
    return bool(inside.any())


def overlaps_walls(geom: ClipGeometry, cable_w: np.ndarray, radius_m: float) -> bool:
    """True when the cable polyline ``cable_w`` (N, 3), W) cuts through a wall of the clip
    (a cable lying in the slot, along it, does not)."""
    f = geom.to_frame(_densify(cable_w, 0.001))
    y = np.abs(f[:, 1])
    hit = ((np.abs(f[:, 0]) <= 0.5 * geom.length_m + radius_m)
           & (y > 0.5 * geom.slot_width_m) & (y < 0.5 * geom.slot_width_m + CLIP_WALL_M + radius_m)
           & (f[:, 2] < geom.wall_top_m + radius_m))
    return bool(hit.any())


def _densify(points: np.ndarray, step: float) -> np.ndarray:
    """The polyline with every segment split into ceil(length / step) equal parts
    (vectorised: the ground truth calls this at every control cycle)."""
    pts = np.asarray(points, dtype=float)
    a, b = pts[:-1], pts[1:]
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / step).astype(int))
    seg = np.repeat(np.arange(len(a)), n)
    k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n) + 1
    t = (k / np.repeat(n, n))[:, None]
    return np.concatenate([pts[:1], a[seg] + t * (b[seg] - a[seg])])


def defaults_xml() -> str:
    """``<default>`` classes used by the scene: clip, table."""
    return f"""
    <default class="clip">
      <geom condim="3" friction="{CLIP_FRICTION} 0.005 0.0001" solref="{_fmt(CLIP_SOLREF)}"
            solimp="{_fmt(CLIP_SOLIMP)}" priority="{CLIP_PRIORITY}" rgba=".2 .45 .8 1"/>
    </default>
    <default class="table">
      <geom condim="3" friction="{TABLE_FRICTION} 0.005 0.0001" rgba=".62 .55 .45 1"/>
    </default>"""


def table_xml(scene: SceneConfig) -> str:
    """MJCF of the table: a collision plane at ``top_z_m`` (half the contacts of a box) and
    a visual-only box below it."""
    t = scene.table
    half = [0.5 * t.size_m[0], 0.5 * t.size_m[1]]
    return (f'<geom name="table" class="table" type="plane" size="{_fmt([*half, 0.05])}" '
            f'pos="{_fmt([t.center_m[0], t.center_m[1], t.top_z_m])}"/>\n    '
            f'<geom name="table_body" class="table" type="box" contype="0" conaffinity="0" '
            f'size="{_fmt([*half, 0.5 * t.thickness_m])}" '
            f'pos="{_fmt([t.center_m[0], t.center_m[1], t.top_z_m - 0.5 * t.thickness_m - 1e-4])}"/>')


def clamp_visual_xml(scene: SceneConfig, cable_name: str = "cable") -> str:
    """Visual-only block around the clamped cable end (the pinned edge does the holding)."""
    d = scene.cable.material.diameter_m
    seg = scene.cable.length_m / (scene.cable.n_vertices - 1)
    return (f'<geom name="clamp_block" type="box" contype="0" conaffinity="0" '
            f'size="{_fmt([0.5 * seg + 0.004, 0.012, 0.5 * d + 0.004])}" '
            f'pos="{_fmt([0.5 * seg - 0.002, 0, 0])}" rgba=".25 .3 .35 1"/>')
