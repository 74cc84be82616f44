"""The cable (DLO) as a MuJoCo 4 flex rod, its initial shape, and polyline geometry.

The cable is a ``<flexcomp type="direct" dim="1">`` discrete elastic rod (bending and
torsion from ``<elasticity young poisson>``, stretching prevented by ``<edge
equality="true">``). Its first edge is clamped (``<pin id="0 1"/>``) to a static body at
the clamp pose. The rest shape (the flex's reference configuration, :func:`cable_rest_points_w`)
is the planar curve level with the clamp, so a "random" cable keeps its curves (like a real
cable's set) while a "straight" one is straight at rest. The initial shape
(:func:`cable_points_w`, set through the vertices' slide joints by ``World.make_data``) drapes
the cable from a raised clamp to the table as a heavy elastic beam would
(:func:`drape_length_m`): a stiff cable is bent by its weight, not born bent. With
``clamp.drape: set`` the rest shape is the initial shape instead, which drops from the clamp
to the table over DRAPE_SET_LENGTH_M (a cable laid down bent).

Contact: the cable has contact priority 1, so *its* friction (the preset's) and the
solref/solimp below apply to all of its contacts (gel pads, table, fixtures with lower
priority). Values tuned with the V-drag test (tests/sim/test_cable.py) and the gel
indentation under load (docs/scene.md "Gel softness": 0.5 mm at 1.2 N, like a GelSight Mini).
"""

from __future__ import annotations

import math

import numpy as np

from routing.errors import ConfigError
from routing.robot_description import GEL_SIZE_M
from routing.scene import CableConfig, ClampConfig, SceneConfig, TableConfig

#: Contact parameters of every cable contact (the cable has the highest priority but fixtures).
CABLE_SOLREF: tuple[float, float] = (0.004, 1.0)
#: solimp at the reference vertex mass CONTACT_REF_VERTEX_MASS_KG (default usb cable); see
#: :func:`contact_solimp` for other masses.
CABLE_SOLIMP: tuple[float, float, float] = (0.95, 0.99, 0.001)
CONTACT_REF_VERTEX_MASS_KG = 0.020 * 1.0 / 51  # usb, 1 m, 51 vertices
#: condim 4: torsional friction too. The real pad-cable contact is a line along the gel
#: (14.3 mm) that resists spinning about its normal with a torque of about mu N L / 4
#: (3.6 mm x N for the gel's mu 1); the rod's contacts are points, so that torque is the
#: torsional coefficient CABLE_TORSION_M (m, x normal force). Without it a pinched cable
#: pivots freely in the grasp and cannot be pressed into a clip. 5 mm: 3.6 mm holds
#: seated cables in flap clips less reliably (tests/sim/test_scene.py).
CABLE_CONDIM = 4
CABLE_TORSION_M = 0.005
CABLE_PRIORITY = 1
#: Stretch constraint of the rod's edges (timeconst s, damping ratio).
EDGE_SOLREF: tuple[float, float] = (0.004, 1.0)
#: Clearance (m) between the cable's surface and the table in the initial pose.
INITIAL_CLEARANCE_M = 2e-4
#: Arc length (m) of the stress-free cosine drop from a raised clamp with ``clamp.drape: set``.
DRAPE_SET_LENGTH_M = 0.15
#: Standard gravity (m/s^2), for the drape's length.
GRAVITY_M_S2 = 9.81
#: The drape from a raised clamp is at least this many clamp heights long (arc length), so
#: that its steepest slope stays below ~0.7 for limp cables (the beam formula's L -> 0).
MIN_DRAPE_PER_HEIGHT = 2.5
#: Length (m) at the clamped end that stays straight in the random shape.
STRAIGHT_LEAD_M = 0.06


def contact_friction(mu: float) -> tuple[float, float, float]:
    """MuJoCo friction (sliding, torsional m, rolling m) of the cable's contacts for the
    sliding coefficient ``mu``."""
    return (mu, CABLE_TORSION_M, 1e-4)


def _fmt(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.ravel(values))


def cable_height_w(scene: SceneConfig) -> float:
    """Height (m, W) of the cable axis lying on the table."""
    return scene.table.top_z_m + scene.cable.material.radius_m + INITIAL_CLEARANCE_M


def _curve_xy(cable: CableConfig, clamp: ClampConfig, rng: np.random.Generator | None,
              scale: float = 1.0) -> np.ndarray:
    n = cable.n_vertices
    s = np.linspace(0.0, cable.length_m, n)
    heading = np.full(n, clamp.yaw_rad)
    if rng is not None:
        # curvature = ramp(s) * sum of three sinusoids in s, scaled to a random peak
        k = np.arange(1, 4)
        amp = rng.normal(size=3) / k
        phase = rng.uniform(0, 2 * np.pi, size=3)
        fine = np.linspace(0.0, cable.length_m, 20 * n)
        ramp = np.clip((fine - STRAIGHT_LEAD_M) / STRAIGHT_LEAD_M, 0.0, 1.0)
        kappa = ramp * (amp[None, :] * np.sin(2 * np.pi * k[None, :] * fine[:, None]
                                               / cable.length_m + phase[None, :])).sum(1)
        peak = np.abs(kappa).max()
        if peak > 0:
            kappa *= scale * rng.uniform(0.5, 1.0) * cable.max_curvature_1_m / peak
        theta_fine = clamp.yaw_rad + np.concatenate(
            [[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(fine))])
        heading = np.interp(s, fine, theta_fine)
    # integrate positions with midpoint headings so that every edge has the same length
    seg = cable.length_m / (n - 1)
    mid = 0.5 * (heading[1:] + heading[:-1])
    mid[0] = clamp.yaw_rad  # the clamped first edge points along the clamp yaw
    xy = np.zeros((n, 2))
    xy[1:, 0] = np.cumsum(seg * np.cos(mid))
    xy[1:, 1] = np.cumsum(seg * np.sin(mid))
    return xy + np.asarray(clamp.position_m)


def _self_clearance_ok(xy: np.ndarray, min_dist: float) -> bool:
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    n = len(xy)
    idx = np.arange(n)
    far = np.abs(idx[:, None] - idx[None, :]) > 3
    return bool((d[far] > min_dist).all()) if far.any() else True


def _on_table(xy: np.ndarray, table: TableConfig) -> bool:
    return all(table.contains(float(x), float(y)) for x, y in xy)


def _cuts_a_fixture(scene: SceneConfig, xy: np.ndarray) -> bool:
    from sim.fixtures import clip_geometry, overlaps_walls

    pts = np.column_stack([xy, np.full(len(xy), cable_height_w(scene))])
    r = scene.cable.material.radius_m
    return any(overlaps_walls(clip_geometry(f, scene), pts, r) for f in scene.fixtures)


def _planar_xy(scene: SceneConfig) -> np.ndarray:
    """(N, 2) planar curve of the cable in W (m) from the clamp, vertices one segment apart.

    "random" draws a smooth planar curve from ``scene.cable.seed``; it retries (smaller
    curvature, new draws) until the curve is on the table, does not come close to itself
    and does not cut through a fixture.
    """
    cable, clamp = scene.cable, scene.clamp
    if cable.shape == "straight":
        xy = _curve_xy(cable, clamp, None)
    else:
        seed = 0 if cable.seed is None else cable.seed
        rng = np.random.default_rng(seed)
        min_dist = max(3.0 * cable.material.diameter_m, 0.02)
        for attempt in range(60):
            scale = 0.8 ** (attempt // 10)
            xy = _curve_xy(cable, clamp, rng, scale)
            if (_on_table(xy, scene.table) and _self_clearance_ok(xy, min_dist)
                    and not _cuts_a_fixture(scene, xy)):
                break
        else:
            (x0, x1), (y0, y1) = scene.table.x_range(), scene.table.y_range()
            raise ConfigError(
                f"scene.cable.shape: no random {cable.length_m:g} m curve from the clamp at "
                f"({clamp.position_m[0]:g}, {clamp.position_m[1]:g}) fits on the table "
                f"clear of the fixtures "
                f"(x in {x0:g} .. {x1:g}, y in {y0:g} .. {y1:g} m) after 60 draws of seed "
                f"{seed}; valid: move the clamp, shorten the cable or use 'straight'")
    if not _on_table(xy, scene.table):
        raise ConfigError("scene.cable.length_m: the cable leaves the table; valid: a length and "
                          "clamp pose that keep it on the table")
    return xy


def cable_shapes_w(scene: SceneConfig) -> tuple[np.ndarray, np.ndarray]:
    """(rest, initial) (N, 3) vertex positions of the cable in W (m), from the clamped end,
    from one draw of the planar curve.

    rest: the planar curve level with the clamp (the flex's reference configuration; its
    edges are the cable's segments). initial: that curve lying on the table after the drape
    from a raised clamp (:func:`clamp_drape_m`); every edge keeps its rest length, the plan
    view following the planar curve by the horizontal part of each edge (the far end draws
    in by the arc length the drape takes). With ``clamp.drape: set`` both are the planar
    curve with the drop added (edges lengthened where it drops)."""
    xy = _planar_xy(scene)
    dz = clamp_drape_m(scene)
    lying = cable_height_w(scene)
    if scene.clamp.drape == "set":
        start = np.column_stack([xy, lying + dz])
        return start, start
    rest = np.column_stack([xy, np.full(len(xy), lying + max(scene.clamp.height_m, 0.0))])
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    run = np.sqrt(np.clip(seg**2 - np.diff(dz) ** 2, 0.0, None))
    s_rest = np.concatenate([[0.0], np.cumsum(seg)])
    s_plan = np.concatenate([[0.0], np.cumsum(run)])
    xy = np.column_stack([np.interp(s_plan, s_rest, xy[:, k]) for k in (0, 1)])
    return rest, np.column_stack([xy, lying + dz])


def cable_rest_points_w(scene: SceneConfig) -> np.ndarray:
    """(N, 3) rest shape of the cable in W (m) (:func:`cable_shapes_w`)."""
    return cable_shapes_w(scene)[0]


def cable_points_w(scene: SceneConfig) -> np.ndarray:
    """Initial (N, 3) vertex positions in W (m), from the clamped end (:func:`cable_shapes_w`)."""
    return cable_shapes_w(scene)[1]


def drape_length_m(scene: SceneConfig) -> float:
    """Arc length (m) over which the cable from a raised clamp reaches the table: the
    touchdown length of a heavy elastic beam clamped level at the clamp's height h above the
    lying cable, L = (72 EI h / w)^(1/4) (EI bending stiffness, w weight per length; level
    and without curvature where it touches down), and at least MIN_DRAPE_PER_HEIGHT h.
    0 when the clamp is on the table. usb 0.29 m, power 0.46 m, rope 0.15 m, wire 0.78 m,
    tube 0.22 m at h = 0.05 m."""
    h = scene.clamp.height_m
    if h <= 0.0:
        return 0.0
    mat = scene.cable.material
    w = mat.linear_density_kg_m * GRAVITY_M_S2
    return max((72.0 * mat.bending_stiffness_nm2 * h / w) ** 0.25, MIN_DRAPE_PER_HEIGHT * h)


def clamp_drape_m(scene: SceneConfig) -> np.ndarray:
    """Initial height (N,) of each vertex above the lying height, m: ``clamp.height_m`` for
    the clamped edge, then the heavy beam's drape h (4 v^3 - 3 v^4), v = 1 - sigma / L
    (sigma the arc length past the clamped edge, L :func:`drape_length_m`) down to the table.
    Level everywhere with ``hold_far_end``; zero when the clamp is on the table. With
    ``clamp.drape: set`` a cosine drop over DRAPE_SET_LENGTH_M instead."""
    h = scene.clamp.height_m
    n = scene.cable.n_vertices
    if h <= 0.0:
        return np.zeros(n)
    if scene.clamp.hold_far_end:
        return np.full(n, h)
    s = np.linspace(0.0, scene.cable.length_m, n)
    lead = scene.cable.length_m / (n - 1)
    if scene.clamp.drape == "set":
        u = np.clip((s - lead) / DRAPE_SET_LENGTH_M, 0.0, 1.0)
        return h * 0.5 * (1.0 + np.cos(np.pi * u))
    v = np.clip(1.0 - (s - lead) / drape_length_m(scene), 0.0, 1.0)
    return h * (4.0 * v**3 - 3.0 * v**4)


def vertex_mass_kg(scene: SceneConfig) -> float:
    """Mass of one free flex vertex (kg): the flexcomp spreads the mass over all points."""
    return scene.cable.material.linear_density_kg_m * scene.cable.length_m / scene.cable.n_vertices


def contact_solimp(scene: SceneConfig) -> tuple[float, float, float]:
    """solimp of the cable's contacts, scaled so the contact stiffness in N/m does not
    depend on the vertex mass.

    MuJoCo's soft contact force at a given penetration is proportional to the effective mass
    at the contact times d / (1 - d) (d: the solimp impedance). A light rope would be
    indented 3x deeper than a USB cable by the same gel force; scaling d / (1 - d) by
    ``CONTACT_REF_VERTEX_MASS_KG / vertex mass`` gives every preset the indentation of the
    reference (docs/scene.md "Gel softness").
    """
    scale = CONTACT_REF_VERTEX_MASS_KG / vertex_mass_kg(scene)

    def rescale(d: float) -> float:
        ratio = d / (1.0 - d) * scale
        return min(ratio / (1.0 + ratio), 0.9999)

    dmin, dmax, width = CABLE_SOLIMP
    return (rescale(dmin), rescale(dmax), width)


def cable_xml(scene: SceneConfig, name: str = "cable", extra: str = "") -> str:
    """MJCF ``<body>`` (static, at the clamp) holding the cable flexcomp, as a string.

    Vertex i of the flex is the i-th point of :func:`cable_rest_points_w` (the reference
    configuration; ``World.make_data`` moves the free vertices to :func:`cable_points_w`);
    vertices 0 and 1 are pinned to the body ``{name}_clamp``. ``extra`` is MJCF put inside
    that body.
    """
    mat = scene.cable.material
    pts_w = cable_rest_points_w(scene)
    origin = pts_w[0].copy()
    c, s = math.cos(scene.clamp.yaw_rad), math.sin(scene.clamp.yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    pts_b = (pts_w - origin) @ rot  # rows: R^T (p - o)
    n = len(pts_b)
    elements = _fmt(np.column_stack([np.arange(n - 1), np.arange(1, n)]).astype(int))
    mass = mat.linear_density_kg_m * scene.cable.length_m
    quat = (math.cos(0.5 * scene.clamp.yaw_rad), 0.0, 0.0, math.sin(0.5 * scene.clamp.yaw_rad))
    pins = f"0 1 {n - 2} {n - 1}" if scene.clamp.hold_far_end else "0 1"
    rgba = {"usb": ".15 .15 .15 1", "power": ".05 .05 .05 1", "rope": ".85 .75 .55 1",
            "wire": ".8 .2 .1 1", "tube": ".7 .85 .9 1"}.get(mat.name, ".3 .3 .6 1")
    return f"""
    <body name="{name}_clamp" pos="{_fmt(origin)}" quat="{_fmt(quat)}">
      {extra}
      <flexcomp name="{name}" type="direct" dim="1" radius="{mat.radius_m:.6g}" mass="{mass:.6g}"
                rgba="{rgba}" point="{_fmt(pts_b)}" element="{elements}">
        <elasticity young="{mat.young_pa:.6g}" poisson="{mat.poisson:.6g}" damping="{mat.damping_s:.6g}"/>
        <edge equality="true" solref="{_fmt(EDGE_SOLREF)}"/>
        <contact condim="{CABLE_CONDIM}" friction="{_fmt(contact_friction(mat.friction))}"
                 solref="{_fmt(CABLE_SOLREF)}" solimp="{_fmt(contact_solimp(scene))}"
                 priority="{CABLE_PRIORITY}" selfcollide="none"/>
        <pin id="{pins}"/>
      </flexcomp>
    </body>"""


# --------------------------------------------------------------------------- polyline geometry

def arc_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (N,) of a (N, 3) polyline from its first point, m."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(seg)])


def closest_point(points: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Closest point of a (N, 3) polyline to ``query`` (3,).

    Returns (point (3,), arc length from the first vertex (m), distance (m)).
    """
    a, b = points[:-1], points[1:]
    ab = b - a
    denom = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-18)
    t = np.clip(np.einsum("ij,ij->i", query - a, ab) / denom, 0.0, 1.0)
    q = a + t[:, None] * ab
    dist = np.linalg.norm(q - query, axis=1)
    i = int(np.argmin(dist))
    s = arc_lengths(points)
    return q[i], float(s[i] + t[i] * math.sqrt(denom[i])), float(dist[i])


# --------------------------------------------------------------------------- V-pad test rig

# GelSight Mini gel area GEL_SIZE_M (m): routing.robot_description.


def v_pads_frames(center_w: np.ndarray, opening_rad: float, radius_m: float,
                  axis_yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Poses (4x4, W) of two gel pad frames forming a V that holds a cable of ``radius_m``
    whose axis passes through ``center_w`` (3,) along yaw ``axis_yaw_rad``.

    Pad frames follow the sensor convention: z is the gel normal pointing out of the gel
    (towards the cable), y runs along the finger (up the V), x along the cable. The two
    gel planes meet below the cable at the V's apex; ``opening_rad`` is the angle between
    them. Each gel centre is placed so that the cable touches both planes.
    """
    half = 0.5 * opening_rad
    s, c = math.sin(half), math.cos(half)
    cy, sy = math.cos(axis_yaw_rad), math.sin(axis_yaw_rad)
    lateral = np.array([-sy, cy, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    apex = np.asarray(center_w, float) - up * (radius_m / s)
    poses = []
    for sign in (1.0, -1.0):
        z = sign * c * lateral + s * up
        y = -sign * s * lateral + c * up
        x = np.cross(y, z)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([x, y, z])
        # cable axis touches the plane at height radius/s above the apex: put the gel centre
        # 40 % of the gel length above the apex so the cable lies inside the footprint
        pose[:3, 3] = apex + y * (0.4 * GEL_SIZE_M[1])
        poses.append(pose)
    return poses[0], poses[1]


def v_pads_xml(poses: tuple[np.ndarray, np.ndarray], thickness_m: float = 0.003) -> str:
    """Two mocap bodies ``pad0``/``pad1`` with a gel box and a site at the gel surface."""
    out = []
    for i, pose in enumerate(poses):
        q = np.zeros(4)
        _mat2quat(pose[:3, :3], q)
        out.append(
            f'<body name="pad{i}" mocap="true" pos="{_fmt(pose[:3, 3])}" quat="{_fmt(q)}">'
            f'<geom name="pad{i}_gel" type="box" condim="3" friction="1.0 0.005 0.0001" '
            f'size="{_fmt([0.5 * GEL_SIZE_M[0], 0.5 * GEL_SIZE_M[1], 0.5 * thickness_m])}" '
            f'pos="0 0 {-0.5 * thickness_m:.6g}" rgba=".85 .85 .9 .7"/>'
            f'<site name="pad{i}_surface" size="0.001"/></body>')
    return "\n    ".join(out)


def v_pads_poses_w(model, data) -> tuple[np.ndarray, np.ndarray]:
    """Current poses (4x4, W) of the mocap pads ``pad0``/``pad1`` of :func:`v_pads_xml`."""
    poses = []
    for i in range(2):
        body = model.body(f"pad{i}").id
        pose = np.eye(4)
        pose[:3, :3] = data.xmat[body].reshape(3, 3)
        pose[:3, 3] = data.xpos[body]
        poses.append(pose)
    return poses[0], poses[1]


def _mat2quat(rot: np.ndarray, out: np.ndarray) -> None:
    # Shepperd's method, w first (MuJoCo convention)
    m = rot
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        out[:] = (0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                  (m[1, 0] - m[0, 1]) / s)
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        out[:] = ((m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s,
                  (m[0, 2] + m[2, 0]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        out[:] = ((m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s,
                  (m[1, 2] + m[2, 1]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        out[:] = ((m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s,
                  0.25 * s)


def between_pads(cable_w: np.ndarray, pad_poses: tuple[np.ndarray, np.ndarray],
                 radius_m: float, gel_size_m: tuple[float, float] = GEL_SIZE_M
                 ) -> tuple[bool, np.ndarray, float]:
    """Geometric test: does the cable pass between two gel pads?

    Takes the cable polyline point closest to the midpoint of the two pad (sensor) frames;
    it is between the pads when, in *each* pad frame, it lies within the gel footprint
    (|x| <= size_x/2 + r, |y| <= size_y/2 + r) and on the outer side of the gel plane
    (-r < z < 4 r, i.e. touching or near the gel, not behind it). Returns (between, point
    (3,) in W, arc length of the point from the clamped end (m)).
    """
    mid = 0.5 * (pad_poses[0][:3, 3] + pad_poses[1][:3, 3])
    p, s, _ = closest_point(cable_w, mid)
    ok = True
    for pose in pad_poses:
        local = pose[:3, :3].T @ (p - pose[:3, 3])
        ok &= (abs(local[0]) <= 0.5 * gel_size_m[0] + radius_m
               and abs(local[1]) <= 0.5 * gel_size_m[1] + radius_m
               and -radius_m < local[2] < 4.0 * radius_m)
    return bool(ok), p, s
