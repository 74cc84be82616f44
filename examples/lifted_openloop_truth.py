"""Ground truth of the lifted-cable follow (paper Sec. IV-C-4), tactile feedback on / off.

Runs ``trees/lifted_follow.yaml`` (clamp yaw as ``routing experiment lifted`` seed N) on the
sim backend and records, at every control cycle of ``FollowWhileHolding``:

- the fingers' misalignment: angle (deg) between the two sensors' x axes (the V's axis on
  each tip; 0 when the tips are aligned with each other), and between each sensor's x axis
  and the cable tangent there (in the gel plane);
- the V's opening: angle (deg) between the two gel normals;
- the hand servos: tracking error ctrl - q (mrad) and actuator torque (N m) per joint, and
  the number of cycles at the torque limit;
- the cable's contact force on each gel (N, normal part and total) and where the cable
  lies in each pad frame (y: along the V's depth, + is towards the V's open top);
- whether the cable is between the pads (``sim.cable.between_pads``).

Diagnostic only (ground truth; the skills see none of it). Usage::

    python examples/lifted_openloop_truth.py --seed 0 --tactile off [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: The V's bottom point on each tip (tip frame, m; routing.ik.experiments.V_SHAPE_POINT_IN_TIP).
V_BOTTOM_IN_TIP_M = np.array([0.0, -0.012, 0.0])
sys.path.insert(0, str(ROOT))


def _angle_deg(a: np.ndarray, b: np.ndarray, signed_free: bool = True) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    if signed_free:
        c = abs(c)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def run(seed: int, tactile_on: bool, max_sim_s: float = 45.0, servo: dict | None = None,
        tree: Path | None = None, node: str = "FollowWhileHolding") -> dict:
    """One trial; ``servo`` (diagnostic what-if) replaces the hand actuators' ``kp`` (N m/rad,
    also the controller's), ``kv`` (N m s/rad), ``tau`` (torque limit, N m) and ``side``
    (factor on kp and kv of joint "0") in the compiled model. ``tree``: another tree file
    (episode ``seed`` of its ``randomize:``; ``tactile_on`` False = blank frames, as
    ``routing run --tactile off``), recorded while the leaf named ``node`` runs."""
    import mujoco
    import py_trees
    import yaml
    from py_trees.common import Status

    from routing.backend import HAND_JOINT_NAMES
    from routing.tree.loader import load_tree
    from sim.backend import create
    from sim.experiments import paper
    from sim.robot import robot_index
    from sim.tactile_placeholder import sensor_poses_w

    if tree is None:
        exp = paper.EXPERIMENTS["lifted"]
        cell = exp.cells[0 if tactile_on else 1]
        doc, info = cell.make(seed)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "tree.yaml"
            path.write_text(yaml.safe_dump(doc, sort_keys=False))
            tf = load_tree(path)
            bundle = create(scene=tf.scene, seed=seed, tactile="gelsight")
    else:
        from routing.app import compose

        compose()  # registers the skills (the experiment's branch gets them from cell.make)
        tf, info = load_tree(tree, seed=seed), {"tree": str(tree)}
        bundle = create(scene=tf.scene, seed=seed, tactile="gelsight" if tactile_on else "placeholder",
                        **(tf.backend_options or {}))
    b, gt = bundle.backend, bundle.ground_truth
    model, data = b.model, b.data
    idx = robot_index(model)
    hand_act = idx.actuator_id[6:]
    hand_q = idx.qpos_adr[6:]
    servo = servo or {}
    if servo:
        import dataclasses

        side = np.array([servo.get("side", 1.0) if n == "0" else 1.0 for n in HAND_JOINT_NAMES])
        kp = servo.get("kp", float(model.actuator_gainprm[hand_act[0], 0]))
        kv = servo.get("kv", float(-model.actuator_biasprm[hand_act[0], 2]))
        model.actuator_gainprm[hand_act, 0] = kp * side
        model.actuator_biasprm[hand_act, 1] = -kp * side
        model.actuator_biasprm[hand_act, 2] = -kv * side
        if "tau" in servo:
            model.actuator_forcerange[hand_act] = [-servo["tau"], servo["tau"]]
            tl = b._limits.torque_nm.copy()
            tl[6:] = servo["tau"]
            b._limits = dataclasses.replace(b._limits, torque_nm=tl)
        b.hand_kp_nm_per_rad = lambda: kp
    tau_lim = np.abs(model.actuator_forcerange[hand_act]).max(axis=1)
    gel = [int(g) for g in idx.gel_geom_id]
    flex_id = 0 if model.nflex else -1

    py_trees.blackboard.Blackboard.clear()
    built = tf.build()
    tf.seed_blackboard()
    root = built.root
    for n in root.iterate():
        n.setup(backend=b)
    tree = py_trees.trees.BehaviourTree(root)
    rows: list[dict] = []
    f6 = np.zeros(6)
    while b.time_s() < max_sim_s:
        tree.tick()
        if root.status in (Status.SUCCESS, Status.FAILURE):
            break
        tip = root.tip()
        b.step()
        if tip is None or tip.name != node:
            continue
        p0, p1 = sensor_poses_w(model, data)
        x0, x1 = p0[:3, 0], p1[:3, 0]
        verts = gt.cable_vertices_w()
        # cable tangent near each sensor
        tang, ylocal, zlocal = [], [], []
        for p in (p0, p1):
            d = np.linalg.norm(verts - p[:3, 3], axis=1)
            k = int(np.clip(np.argmin(d), 1, len(verts) - 2))
            t = verts[k + 1] - verts[k - 1]
            tang.append(t)
            loc = p[:3, :3].T @ (verts[k] - p[:3, 3])
            ylocal.append(float(loc[1]))
            zlocal.append(float(loc[2]))
        fn, ft = [0.0, 0.0], [0.0, 0.0]
        for i in range(data.ncon):
            c = data.contact[i]
            for k in (0, 1):
                if gel[k] in (int(c.geom[0]), int(c.geom[1])) and flex_id in (int(c.flex[0]), int(c.flex[1])):
                    mujoco.mj_contactForce(model, data, i, f6)
                    fn[k] += max(float(f6[0]), 0.0)
                    ft[k] += float(np.linalg.norm(f6[:3]))
        vb = [p[:3, :3] @ V_BOTTOM_IN_TIP_M + p[:3, 3] for p in (p0, p1)]
        d01 = p1[:3, 3] - p0[:3, 3]
        err = data.ctrl[hand_act] - data.qpos[hand_q]
        tau = data.actuator_force[hand_act]
        rows.append({
            "t": b.time_s(), "between": bool(gt.cable_between_pads()),
            "arc": gt.grasp_arc_length_m(),
            "tips_deg": _angle_deg(x0, x1),
            "v_deg": _angle_deg(p0[:3, 2], p1[:3, 2], signed_free=False),
            "cable_idx_deg": _angle_deg(x0, tang[0]), "cable_thumb_deg": _angle_deg(x1, tang[1]),
            "err_mrad": (err * 1e3).tolist(), "tau": tau.tolist(),
            "bottoms_mm": float(np.linalg.norm(vb[1] - vb[0]) * 1e3),
            "shift_x_mm": float(np.dot(d01, x0) * 1e3),
            "sat": int(np.sum(np.abs(tau) >= tau_lim * 0.999)),
            "fn": fn, "ft": ft, "y_mm": [y * 1e3 for y in ylocal], "z_mm": [z * 1e3 for z in zlocal],
        })
    res = gt.metrics()
    out = {"seed": seed, "tactile": tactile_on, "info": info, "status": str(root.status),
           "cycles": len(rows), "rows": rows,
           "arc_max_m": res.get("grasp_arc_length_max_m"), "between_end": gt.cable_between_pads(),
           "kp_sim": model.actuator_gainprm[hand_act, 0].tolist(),
           "kv_sim": (-model.actuator_biasprm[hand_act, 2]).tolist(), "tau_lim": tau_lim.tolist()}
    return out


def summary(out: dict) -> str:
    rows = out["rows"]
    if not rows:
        return f"seed {out['seed']} tactile {out['tactile']}: no follow cycles ({out['status']})"
    a = lambda k: np.array([r[k] for r in rows], dtype=float)  # noqa: E731
    held = a("between")
    lost = next((r["t"] for r in rows if not r["between"]), None)
    err = np.abs(np.array([r["err_mrad"] for r in rows]))
    tau = np.abs(np.array([r["tau"] for r in rows]))
    fn = np.array([r["fn"] for r in rows])
    ft = np.array([r["ft"] for r in rows])
    y = np.array([r["y_mm"] for r in rows])
    t0 = rows[0]["t"]
    lines = [f"seed {out['seed']} tactile {'on' if out['tactile'] else 'off'}: {out['status']}, "
             f"arc max {out['arc_max_m']}, between at end {out['between_end']}, "
             f"held {held.mean():.2f} of {len(rows)} follow cycles, first out at "
             f"{'-' if lost is None else f'{lost - t0:.2f} s'}",
             f"  tips x-axes angle deg: mean {a('tips_deg').mean():.1f} max {a('tips_deg').max():.1f}; "
             f"V (normals) mean {a('v_deg').mean():.1f} max {a('v_deg').max():.1f}; "
             f"cable vs index x mean {a('cable_idx_deg').mean():.1f}, "
             f"vs thumb x {a('cable_thumb_deg').mean():.1f}",
             f"  V bottoms gap mm: mean {a('bottoms_mm').mean():.1f} max {a('bottoms_mm').max():.1f}; "
             f"tips shifted along x mm: mean {a('shift_x_mm').mean():.1f} min {a('shift_x_mm').min():.1f} "
             f"max {a('shift_x_mm').max():.1f}",
             f"  servo |err| mrad max per joint {np.round(err.max(axis=0), 1).tolist()}",
             f"  |tau| N m max per joint {np.round(tau.max(axis=0), 3).tolist()}; saturated joint-cycles "
             f"{int(a('sat').sum())}",
             f"  cable force on gels N (normal) median {np.round(np.median(fn, axis=0), 2).tolist()} "
             f"max {np.round(fn.max(axis=0), 2).tolist()}; total max {np.round(ft.max(axis=0), 2).tolist()}",
             f"  cable y in pad frames mm: min {np.round(y.min(axis=0), 1).tolist()} "
             f"max {np.round(y.max(axis=0), 1).tolist()}"]
    # time series every 2 s
    for r in rows[:: max(1, int(2.0 / (rows[1]['t'] - rows[0]['t'])) if len(rows) > 1 else 1)]:
        lines.append(f"   t {r['t'] - t0:5.2f} between {int(r['between'])} tips {r['tips_deg']:5.1f} "
                     f"gap {r['bottoms_mm']:4.1f} dx {r['shift_x_mm']:5.1f} V {r['v_deg']:5.1f} "
                     f"cab/idx {r['cable_idx_deg']:5.1f} fn {r['fn'][0]:.2f}/{r['fn'][1]:.2f} "
                     f"y {r['y_mm'][0]:5.1f}/{r['y_mm'][1]:5.1f} sat {r['sat']} "
                     f"err {np.round(r['err_mrad'], 0).astype(int).tolist()}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tactile", choices=("on", "off"), default="off")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--tree", type=Path, help="another tree (episode --seed of its randomize:)")
    ap.add_argument("--node", default="FollowWhileHolding",
                    help="name of the leaf to record")
    ap.add_argument("--kp", type=float, help="what-if: hand servo kp, N m/rad")
    ap.add_argument("--kv", type=float, help="what-if: hand servo kv, N m s/rad")
    ap.add_argument("--tau", type=float, help="what-if: hand servo torque limit, N m")
    ap.add_argument("--side", type=float, help='what-if: kp, kv factor on joint "0"')
    args = ap.parse_args(argv)
    servo = {k: getattr(args, k) for k in ("kp", "kv", "tau", "side") if getattr(args, k) is not None}
    out = run(args.seed, args.tactile == "on", servo=servo, tree=args.tree, node=args.node,
              max_sim_s=45.0 if args.tree is None else 60.0)
    out["servo_whatif"] = servo
    print(summary(out))
    if args.json:
        args.json.write_text(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
