"""Compose the MuJoCo world (robot + table + clamp + cable + fixtures) from a SceneConfig.

The scene part is generated MJCF text (:func:`scene_xml`); with ``robot=True`` it is
merged into the robot's MJCF (``sim.robot.ROBOT_XML``) with ElementTree: the robot keeps
its bodies, defaults, actuators and keyframes, and the scene adds its defaults, bodies and
the simulator options below. Generated text is used (rather than MjSpec attach) so that
names stay unprefixed (``joint_1``, ``cable``, ``fixture_<name>``); composition of the
default scene takes a few tens of ms (``build_world(...).compile_s``).

Physics options: ``integrator="discrete"`` (required by the rod elasticity), Newton
solver, elliptic cones, timestep ``timestep_s`` (default 2.3 ms; the backend shortens it to
divide the control period: 1/90 s / 5 = 2.22 ms).
"""

from __future__ import annotations

import copy
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from routing.errors import BackendError, ConfigError, ModelError
from routing.scene import SceneConfig, default_scene
from sim import install_mujoco_warning_log
from sim.cable import cable_points_w, cable_shapes_w, cable_xml
from sim.fixtures import (
    ClipGeometry,
    clamp_visual_xml,
    clip_geometry,
    clip_xml,
    defaults_xml,
    overlaps_walls,
    table_xml,
)

install_mujoco_warning_log()

CABLE_NAME = "cable"
#: Longest physics step, s (docs/scene.md "Performance" for the measurements behind it).
DEFAULT_TIMESTEP_S = 0.0023


@dataclass
class World:
    """A compiled world and the names/ids the backend and ground truth need."""

    model: mujoco.MjModel
    scene: SceneConfig
    xml: str
    clips: dict[str, ClipGeometry]
    has_robot: bool
    compile_s: float
    flex_id: int = 0
    info: dict = field(default_factory=dict)

    def make_data(self) -> mujoco.MjData:
        """Fresh MjData at the initial state (robot keyframe "home" when present; the cable
        in its initial shape :func:`sim.cable.cable_points_w`, moved there from its rest
        shape through the free vertices' slide joints)."""
        data = mujoco.MjData(self.model)
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        if key >= 0:
            mujoco.mj_resetDataKeyframe(self.model, data, key)
        mujoco.mj_forward(self.model, data)
        if self.flex_id >= 0:
            rest, start = cable_shapes_w(self.scene)
            if not np.array_equal(start, rest):
                move_free_vertices(self, data, start)
        return data


def _options_xml(timestep_s: float) -> str:
    return (f'<option timestep="{timestep_s:.6g}" integrator="discrete" solver="Newton" '
            f'cone="elliptic" tolerance="1e-6" iterations="50"/>')


def _camera_xml(name: str, pos: tuple, target: tuple, up: tuple = (0.0, 0.0, 1.0)) -> str:
    """A fixed camera at ``pos`` looking at ``target`` (W, m)."""
    p, t = np.asarray(pos, float), np.asarray(target, float)
    z = (p - t) / np.linalg.norm(p - t)  # MuJoCo cameras look along -z
    x = np.cross(np.asarray(up, float), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    axes = " ".join(f"{v:.4f}" for v in (*x, *y))
    return f'<camera name="{name}" pos="{p[0]:.4f} {p[1]:.4f} {p[2]:.4f}" xyaxes="{axes}"/>'


#: Named cameras of the world: "hand" (robot only) looks at the index fingertip from a fixed
#: point beside the work area and follows it; "work" frames the clamp, the fixtures, the targets
#: and the cable's first 0.5 m; "overview" and "top" show the whole table.
CAMERA_NAMES: tuple[str, ...] = ("hand", "work", "overview", "top")
#: Field of view of the "hand" and "work" cameras, deg.
CLOSE_FOVY_DEG = 40.0
#: Distance of the "hand" camera from the work area's centre, m.
HAND_CAMERA_DISTANCE_M = 0.9
#: Body the "hand" camera keeps in the image centre: the index fingertip (the cable is there).
HAND_CAMERA_TARGET = "fingertip"


def work_area(scene: SceneConfig) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius (m) of the work area: clamp, fixtures, targets and the first
    0.5 m of the cable's initial shape (where the hand works), seen from above."""
    pts = [np.array([*scene.clamp.position_m, scene.clamp.height_m])]
    pts += [np.array([*f.position_m, f.height_m]) for f in scene.fixtures]
    pts += [np.asarray(t, dtype=float) for t in scene.targets.values()]
    cable = cable_points_w(scene)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(cable, axis=0), axis=1))])
    pts += list(cable[s <= 0.5])
    P = np.vstack(pts)
    lo, hi = P.min(axis=0), P.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.12, 0.5 * float(np.linalg.norm((hi - lo)[:2])))
    return centre, radius


def _close_cameras_xml(scene: SceneConfig, robot: bool) -> str:
    """The "work" camera (and with the robot the "hand" camera), seen from -y (the clamp's
    side), a little from +x and 27 deg above the table: the fingertips under the palm, the
    cable between them and the fixtures stay in view (the arm is behind, not in front)."""
    centre, radius = work_area(scene)
    view = np.array([0.3, -1.0, 0.55])
    view /= np.linalg.norm(view)
    dist = 1.25 * radius / np.tan(np.radians(CLOSE_FOVY_DEG / 2))
    target = centre + np.array([0.0, 0.0, 0.03])
    out = [_camera_xml("work", target + dist * view, target).replace(
        "/>", f' fovy="{CLOSE_FOVY_DEG:g}"/>')]
    if robot:
        pos = target + HAND_CAMERA_DISTANCE_M * view
        out.append(f'<camera name="hand" mode="targetbody" target="{HAND_CAMERA_TARGET}" '
                   f'fovy="{CLOSE_FOVY_DEG:g}" '
                   f'pos="{pos[0]:.4f} {pos[1]:.4f} {pos[2]:.4f}"/>')
    return "\n    ".join(out)


def scene_xml(scene: SceneConfig, timestep_s: float = DEFAULT_TIMESTEP_S,
              extra_worldbody: str = "", extra_default: str = "") -> str:
    """Full MJCF text of the scene without the robot (table, clamp, cable, clips)."""
    clips = "\n    ".join(clip_xml(clip_geometry(f, scene)) for f in scene.fixtures)
    t = scene.table
    cx, cy = t.center_m
    # angles in radians, as in the robot's MJCF (the clips' hinge ranges and spring refs)
    return f"""<mujoco model="routing_scene_{scene.name}">
  <compiler angle="radian"/>
  {_options_xml(timestep_s)}
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.62 0.70" rgb2="0.18 0.2 0.24"
             width="64" height="64"/>
  </asset>
  <default>{defaults_xml()}{extra_default}
  </default>
  <worldbody>
    <light name="top" pos="{cx:.3g} {cy:.3g} 1.5" dir="0 0 -1" directional="true"/>
    {_camera_xml("overview", (cx + 0.9, cy - 1.0, 0.75), (cx, cy, 0.05))}
    {_camera_xml("top", (cx, cy, 1.6), (cx, cy, 0.0), up=(1.0, 0.0, 0.0))}
    {table_xml(scene)}
    {cable_xml(scene, CABLE_NAME, extra=clamp_visual_xml(scene))}
    {clips}
    {extra_worldbody}
  </worldbody>
</mujoco>"""


def _robot_xml_path() -> Path:
    try:
        from sim.robot import ROBOT_XML
    except ImportError as exc:  # the robot model is another module of the project
        raise BackendError(f"the robot model is not available (sim.robot: {exc}); build the "
                           f"scene with robot=False") from exc
    path = Path(ROBOT_XML)
    if not path.is_file():
        raise ModelError(f"robot MJCF not found: {path}")
    return path


def _absolutise_dirs(root: ET.Element, base: Path) -> None:
    for comp in root.iter("compiler"):
        for key in ("meshdir", "texturedir", "assetdir"):
            if key in comp.attrib and not Path(comp.attrib[key]).is_absolute():
                comp.attrib[key] = str((base / comp.attrib[key]).resolve())
    has_dir = any(k in c.attrib for c in root.iter("compiler")
                  for k in ("meshdir", "assetdir"))
    if not has_dir:
        for tag in ("mesh", "texture", "hfield", "skin"):
            for el in root.iter(tag):
                f = el.attrib.get("file")
                if f and not Path(f).is_absolute():
                    el.attrib["file"] = str((base / f).resolve())


def merge_robot(scene_text: str, robot_path: Path) -> str:
    """Merge the scene MJCF into the robot MJCF; the scene's option replaces the robot's."""
    robot = ET.parse(robot_path).getroot()
    scn = ET.fromstring(scene_text)
    _absolutise_dirs(robot, robot_path.parent)
    for old in robot.findall("option"):
        robot.remove(old)
    robot.insert(0, copy.deepcopy(scn.find("option")))
    if robot.find("visual") is None:
        robot.insert(1, copy.deepcopy(scn.find("visual")))
    else:  # keep the robot's visual settings, but with at least our offscreen size
        rvis, svis = robot.find("visual"), scn.find("visual")
        rglob = rvis.find("global")
        if rglob is None:
            rglob = ET.SubElement(rvis, "global")
        for key, value in svis.find("global").attrib.items():
            if float(rglob.attrib.get(key, 0)) < float(value):
                rglob.attrib[key] = value
    sasset = scn.find("asset")
    if sasset is not None:  # the sky
        rasset = robot.find("asset")
        if rasset is None:
            rasset = ET.SubElement(robot, "asset")
        for el in sasset:
            rasset.append(copy.deepcopy(el))
    rdef = robot.find("default")
    if rdef is None:
        rdef = ET.SubElement(robot, "default")
    for cls in scn.find("default"):
        rdef.append(copy.deepcopy(cls))
    rwb = robot.find("worldbody")
    if rwb is None:
        rwb = ET.SubElement(robot, "worldbody")
    for el in scn.find("worldbody"):
        rwb.append(copy.deepcopy(el))
    robot.attrib["model"] = scn.attrib.get("model", "routing_world")
    return ET.tostring(robot, encoding="unicode")


def _check_clips_clear_of_cable(scene: SceneConfig) -> None:
    pts = cable_points_w(scene)
    r = scene.cable.material.radius_m
    for i, f in enumerate(scene.fixtures):
        if overlaps_walls(clip_geometry(f, scene), pts, r):
            raise ConfigError(
                f"scene.fixtures.{i}.position_m: fixture {f.name!r} at ({f.position_m[0]:g}, "
                f"{f.position_m[1]:g}) with yaw {f.yaw_rad:g} rad cuts the cable's initial shape; "
                f"valid: a position clear of the cable, or on it with the slot along it")


def build_world(scene: SceneConfig | None = None, *, robot: bool = True,
                timestep_s: float = DEFAULT_TIMESTEP_S, extra_worldbody: str = "",
                extra_default: str = "") -> World:
    """Compile the world for ``scene`` (default scene when None), with or without the robot."""
    scene = scene or default_scene()
    if not (1e-4 <= timestep_s <= 0.005):
        raise BackendError(f"timestep_s={timestep_s:g} is out of range; valid: 0.0001 .. 0.005 s")
    t0 = time.perf_counter()
    _check_clips_clear_of_cable(scene)
    text = scene_xml(scene, timestep_s, _close_cameras_xml(scene, robot) + extra_worldbody,
                     extra_default)
    if robot:
        text = merge_robot(text, _robot_xml_path())
    try:
        model = mujoco.MjModel.from_xml_string(text)
    except ValueError as exc:
        raise ModelError(f"the scene {scene.name!r} does not compile: {exc}") from exc
    compile_s = time.perf_counter() - t0
    flex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, CABLE_NAME)
    clips = {f.name: clip_geometry(f, scene) for f in scene.fixtures}
    return World(model=model, scene=scene, xml=text, clips=clips, has_robot=robot,
                 compile_s=compile_s, flex_id=flex_id)


def cable_vertices(world: World, data: mujoco.MjData) -> np.ndarray:
    """(N, 3) cable vertex positions in W (m), from the clamped end."""
    m = world.model
    adr = m.flex_vertadr[world.flex_id]
    num = m.flex_vertnum[world.flex_id]
    return data.flexvert_xpos[adr:adr + num].copy()


def move_free_vertices(world: World, data: mujoco.MjData, points_w: np.ndarray) -> None:
    """Put every free cable vertex at its row of ``points_w`` ((N, 3) in W, m) through its
    slide joints (the clamped vertices stay where they are), then recompute positions."""
    m = world.model
    adr, num = m.flex_vertadr[world.flex_id], m.flex_vertnum[world.flex_id]
    vertex_of = {int(b): i for i, b in enumerate(m.flex_vertbodyid[adr:adr + num])}
    now = data.flexvert_xpos[adr:adr + num].copy()
    for j in range(m.njnt):
        i = vertex_of.get(int(m.jnt_bodyid[j]))
        if i is None or m.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE:
            continue
        parent = int(m.body_parentid[m.jnt_bodyid[j]])
        axis_w = data.xmat[parent].reshape(3, 3) @ m.jnt_axis[j]
        data.qpos[m.jnt_qposadr[j]] += float(axis_w @ (points_w[i] - now[i]))
    mujoco.mj_forward(m, data)


def raise_free_vertices(world: World, data: mujoco.MjData, dz_m: float) -> None:
    """Shift every free cable vertex up by ``dz_m`` (m) through its z slide joint (the two
    clamped vertices stay), then recompute positions. For test rigs that start the cable
    in the air (it falls back to the table)."""
    m = world.model
    adr, num = m.flex_vertadr[world.flex_id], m.flex_vertnum[world.flex_id]
    bodies = set(int(b) for b in m.flex_vertbodyid[adr:adr + num])
    for j in range(m.njnt):
        if (m.jnt_bodyid[j] in bodies and m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
                and abs(m.jnt_axis[j][2]) == 1.0):
            data.qpos[m.jnt_qposadr[j]] += dz_m * m.jnt_axis[j][2]
    mujoco.mj_forward(m, data)
