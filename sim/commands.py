"""``routing sim ...`` and ``routing bench sim`` commands (wired in routing/cli.py).

- ``routing sim view [--scene FILE] [--preset NAME] [--shape straight|random] [--seed N]
  [--no-robot]``: MuJoCo's interactive viewer on a scene; says clearly when there is no display.
- ``routing sim snapshot [FILE] --out scene.png [--camera NAME] [--size WxH]``: a headless
  picture (MUJOCO_GL=egl) of a scene or tree file after the cable has settled.
- ``routing bench sim [--seconds S] [--timestep-s DT] [--json]``: real-time factor of the
  default scene with the robot holding its home posture.

``record_*`` (``routing tactile record``) and ``bench_tactile_*`` (``routing bench
tactile-sim``) belong to the GelSight simulation and are added below by its author.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from routing.errors import ConfigError
from routing.scene import CABLE_SHAPES, DLO_PRESETS, SceneConfig, default_scene, parse_scene


def load_scene_file(path: str | Path) -> SceneConfig:
    """Scene from a YAML file: either a scene mapping or a tree file with a ``scene:`` key."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--scene: no such file {str(p)!r}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from exc
    if isinstance(data, dict) and ("scene" in data or "tree" in data):
        data = data.get("scene")  # a tree file: its scene (none: the default scene)
    if data is None:
        data = {}
    return parse_scene(data, source=str(p))


def _scene_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", metavar="FILE", help="YAML scene (or tree file with scene:)")
    parser.add_argument("--preset", choices=sorted(DLO_PRESETS), help="cable preset")
    parser.add_argument("--shape", choices=CABLE_SHAPES, help="initial cable shape")
    parser.add_argument("--seed", type=int, help="seed of the random cable shape")
    parser.add_argument("--length-m", type=float, help="cable length, m")


def _scene_from_args(args: argparse.Namespace) -> SceneConfig:
    scene = load_scene_file(args.scene) if args.scene else default_scene()
    over: dict = {}
    if args.preset:
        over["preset"] = args.preset
    if args.shape:
        over["shape"] = args.shape
    if args.seed is not None:
        over["seed"] = args.seed
    if args.length_m is not None:
        over["length_m"] = args.length_m
    if over:
        cable = {"preset": over.get("preset", scene.cable.preset
                                    if scene.cable.preset in DLO_PRESETS else "usb"),
                 "length_m": over.get("length_m", scene.cable.length_m),
                 "shape": over.get("shape", scene.cable.shape),
                 "seed": over.get("seed", scene.cable.seed)}
        if cable["seed"] is None:
            del cable["seed"]
        base = parse_scene({"cable": cable, "clamp": {"position_m": list(scene.clamp.position_m),
                                                      "yaw_rad": scene.clamp.yaw_rad}},
                           source="command line")
        scene = replace(scene, cable=base.cable)
    return scene


# ----------------------------------------------------------------------- routing sim view

def view_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing sim view``."""
    _scene_args(parser)
    parser.add_argument("--no-robot", action="store_true", help="scene without the robot")


def view_main(args: argparse.Namespace) -> int:
    """Open the MuJoCo viewer on the scene (exit 2 with a message when there is no display)."""
    from sim.backend import require_display

    scene = _scene_from_args(args)
    require_display()
    import mujoco
    import mujoco.viewer

    from sim.world import build_world

    world = build_world(scene, robot=not args.no_robot)
    data = world.make_data()
    if not args.no_robot:
        from sim.robot import robot_index

        idx = robot_index(world.model)
        data.ctrl[idx.actuator_id] = data.qpos[idx.qpos_adr]
    print(f"routing sim view: scene {scene.name!r}, cable {scene.cable.preset} "
          f"{scene.cable.length_m:g} m ({scene.cable.n_vertices} vertices), "
          f"{len(scene.fixtures)} fixture(s); close the window to exit")
    mujoco.viewer.launch(world.model, data)
    return 0


# ----------------------------------------------------------------------- routing sim snapshot

def snapshot_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing sim snapshot``."""
    parser.add_argument("file", nargs="?", metavar="FILE",
                        help="tree file with a scene: or a scene file (same as --scene)")
    _scene_args(parser)
    parser.add_argument("--out", type=Path, required=True, metavar="OUT.png", help="image file")
    parser.add_argument("--camera", default="work", metavar="NAME",
                        help="named camera: work (default: clamp, fixtures, cable), hand "
                             "(looks at the palm), overview, top")
    parser.add_argument("--size", default="960x720", metavar="WxH",
                        help="image size in pixels (default 960x720, at most 1280x960)")
    parser.add_argument("--no-robot", action="store_true", help="scene without the robot")


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise ConfigError(f"--size: expected WIDTHxHEIGHT in pixels (e.g. 960x720), got "
                          f"{text!r}") from exc
    if not (16 <= w <= 1280 and 16 <= h <= 960):
        raise ConfigError(f"--size {w}x{h} is out of range; valid: 16..1280 x 16..960")
    return w, h


def snapshot_main(args: argparse.Namespace) -> int:
    """Render the scene (after the cable has settled, robot at home) to a PNG, headless."""
    import os
    import sys

    if args.file and args.scene:
        raise ConfigError("give the scene either as FILE or as --scene FILE, not both")
    if args.file:
        args.scene = args.file
    if args.out.suffix.lower() != ".png":
        raise ConfigError(f"--out: expected a .png path, got {str(args.out)!r}")
    size = _parse_size(args.size)
    scene = _scene_from_args(args)
    if ("MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")):
        os.environ["MUJOCO_GL"] = "egl"  # offscreen rendering without a display
    rgb = render_scene(scene, args.camera, size, robot=not args.no_robot)
    import cv2

    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise ConfigError(f"{args.out}: cannot write the image")
    source = args.scene or "the default scene"
    print(f"wrote {args.out} ({size[0]}x{size[1]}, camera {args.camera}, scene of {source})")
    return 0


def render_scene(scene: SceneConfig, camera: str = "hand", size: tuple[int, int] = (960, 720),
                 robot: bool = True):
    """(h, w, 3) uint8 image of ``scene`` after the cable has settled (robot at home)."""
    import mujoco

    from routing.errors import BackendError

    if robot:
        from sim.backend import create

        bundle = create(scene, tactile="placeholder")
        try:
            return bundle.backend.render_rgb(size[0], size[1], camera=camera)
        finally:
            bundle.backend.close()
    from sim.world import build_world

    world = build_world(scene, robot=False)
    data = world.make_data()
    for _ in range(int(0.3 / world.model.opt.timestep)):
        mujoco.mj_step(world.model, data)
    if mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = sorted(world.model.camera(i).name for i in range(world.model.ncam))
        raise BackendError(f"unknown camera {camera!r}; valid: {', '.join(names)}")
    try:
        renderer = mujoco.Renderer(world.model, height=size[1], width=size[0])
        renderer.update_scene(data, camera=camera)
        img = renderer.render().copy()
        renderer.close()
        return img
    except Exception as exc:  # noqa: BLE001 - GL errors come in many types
        raise BackendError(f"no OpenGL context ({type(exc).__name__}: {exc}); headless: "
                           f"apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri and set "
                           f"MUJOCO_GL=egl") from exc


# ----------------------------------------------------------------------- routing bench sim

def bench_sim_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing bench sim``."""
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time, s")
    parser.add_argument("--timestep-s", type=float, default=None,
                        help="max physics step, s (default: the backend's)")
    parser.add_argument("--control-rate-hz", type=float, default=90.0)
    parser.add_argument("--drag-speed-m-s", type=float, default=None,
                        help="also drag the cable through a 30 deg V of two mocap gel pads at "
                             "this speed (m/s): cost with gel contacts")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    _scene_args(parser)


def _drag_bundle(scene: SceneConfig, control_rate_hz: float, timestep_s: float | None):
    """Backend + ground truth of ``scene`` with two mocap gel pads in a 30 deg V around the
    cable 20 cm from the clamp (the cable raised into the V)."""
    import numpy as np

    from routing.backend import BackendBundle
    from sim.backend import SimBackend, SimGroundTruth
    from sim.cable import cable_points_w, v_pads_frames, v_pads_xml
    from sim.world import DEFAULT_TIMESTEP_S, build_world, raise_free_vertices

    pts = cable_points_w(scene)
    i = min(len(pts) - 2, int(round(0.2 / scene.cable.segment_length_m)))
    tangent = pts[i + 1] - pts[i - 1]
    yaw = float(np.arctan2(tangent[1], tangent[0]))
    lift = 0.03
    poses = v_pads_frames(pts[i] + [0, 0, lift], np.radians(30.0),
                          scene.cable.material.radius_m, axis_yaw_rad=yaw)
    world = build_world(scene, robot=True, extra_worldbody=v_pads_xml(poses),
                        timestep_s=timestep_s or DEFAULT_TIMESTEP_S)
    be = SimBackend(world, control_rate_hz=control_rate_hz,
                    timestep_s=timestep_s or DEFAULT_TIMESTEP_S, settle_s=0.0)
    raise_free_vertices(world, be.data, lift)
    for _ in range(int(0.3 / be.control_period_s)):
        be.step()
    bundle = BackendBundle(backend=be, ground_truth=SimGroundTruth(be),
                           info={"n_cable_vertices": scene.cable.n_vertices,
                                 "tactile": "placeholder"})
    return bundle, np.array([np.cos(yaw), np.sin(yaw), 0.0])


def _between_mocap_pads(be, truth) -> bool:
    from sim.cable import between_pads, v_pads_poses_w

    return between_pads(truth.cable_vertices_w(), v_pads_poses_w(be.model, be.data),
                        be.world.scene.cable.material.radius_m)[0]


def bench_sim(scene: SceneConfig | None = None, seconds: float = 10.0,
              timestep_s: float | None = None, control_rate_hz: float = 90.0,
              drag_speed_m_s: float | None = None) -> dict:
    """Run ``seconds`` of the scene with the robot commanded to hold home; return timings.

    With ``drag_speed_m_s``, two mocap gel pads also drag the cable through their V along
    its initial direction (gel-cable contacts in every step)."""
    from sim.backend import create

    if not (0.1 <= seconds <= 600):
        raise ConfigError(f"--seconds {seconds:g} is out of range; valid: 0.1 .. 600")
    if drag_speed_m_s is not None and not (0.001 <= drag_speed_m_s <= 0.2):
        raise ConfigError(f"--drag-speed-m-s {drag_speed_m_s:g} is out of range; valid: "
                          f"0.001 .. 0.2")
    scene = scene or default_scene()
    opts = {} if timestep_s is None else {"timestep_s": timestep_s}
    t0 = time.perf_counter()
    if drag_speed_m_s is None:
        bundle, direction = create(scene, control_rate_hz=control_rate_hz, **opts), None
    else:
        bundle, direction = _drag_bundle(scene, control_rate_hz, timestep_s)
    build_s = time.perf_counter() - t0
    be = bundle.backend
    q = be.robot_q()
    n = int(round(seconds / be.control_period_s))
    ncon = 0
    pad0 = be.data.mocap_pos.copy()
    inside = 0
    t_start = be.time_s()
    from routing.progress import progress

    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in progress(range(n), desc="bench sim", unit="cycle"):
        be.command_arm(q[:6])
        be.command_hand(q[6:])
        if direction is not None:
            travel = min(drag_speed_m_s * (be.time_s() - t_start), 0.5)
            be.data.mocap_pos[:] = pad0 + travel * direction
        be.step()
        be.tactile()
        ncon = max(ncon, be.data.ncon)
        if direction is not None:
            inside += _between_mocap_pads(be, bundle.ground_truth)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_s = be.time_s() - t_start
    extra = {}
    if direction is not None:
        extra = {"drag_speed_m_s": drag_speed_m_s,
                 "fraction_between_pads": inside / n}
    return {**extra,
        "sim_s": sim_s, "wall_s": wall, "cpu_s": cpu,
        "real_time_factor": sim_s / wall, "real_time_factor_cpu": sim_s / cpu,
        "timestep_s": be.model.opt.timestep, "n_substeps": be.n_substeps,
        "control_rate_hz": control_rate_hz, "cable_vertices": bundle.info["n_cable_vertices"],
        "nv": be.model.nv, "max_contacts": ncon, "build_s": build_s,
        "tactile": bundle.info["tactile"],
    }


def bench_sim_main(args: argparse.Namespace) -> int:
    """Print the real-time factor of the default scene (robot holding home)."""
    scene = _scene_from_args(args)
    res = bench_sim(scene, args.seconds, args.timestep_s, args.control_rate_hz,
                    args.drag_speed_m_s)
    if args.json:
        print(json.dumps(res))
    else:
        print(f"sim {res['sim_s']:.2f} s in {res['wall_s']:.2f} s wall ({res['cpu_s']:.2f} s CPU): "
              f"real-time factor {res['real_time_factor']:.2f} (CPU {res['real_time_factor_cpu']:.2f})"
              f"; {res['cable_vertices']} cable vertices, timestep {res['timestep_s'] * 1e3:.3f} ms "
              f"x {res['n_substeps']} per {1e3 / res['control_rate_hz']:.2f} ms cycle, nv "
              f"{res['nv']}, up to {res['max_contacts']} contacts, tactile {res['tactile']}, "
              f"build {res['build_s']:.2f} s")
        if "drag_speed_m_s" in res:
            print(f"drag {res['drag_speed_m_s']:g} m/s: cable between the pads "
                  f"{100 * res['fraction_between_pads']:.1f} % of the cycles")
    return 0


# ----------------------------------------------------------------------- GelSight simulation
# routing tactile record and routing bench tactile-sim: implemented in sim/gelsight_record.py
# and sim/gelsight/ (GelSight sim author); thin wrappers here.

def record_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing tactile record``."""
    from sim.gelsight_record import record_configure as configure

    configure(parser)


def record_main(args: argparse.Namespace) -> int:
    """Record a simulated GelSight sequence in the real recordings' format."""
    from sim.gelsight_record import record_main as run

    return run(args)


def bench_tactile_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing bench tactile-sim``."""
    from sim.gelsight_bench import bench_tactile_configure as configure

    configure(parser)


def bench_tactile_main(args: argparse.Namespace) -> int:
    """Time the GelSight simulation (ms per pair of frames)."""
    from sim.gelsight_bench import bench_tactile_main as run

    return run(args)
