"""The sim backend's tactile seam: :class:`MujocoGelSight` feeds a :class:`GelSightSim`
from a MuJoCo model/data (sensor sites, the cable flex, the geoms touching the gels)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from routing.backend import TactileFrame
from routing.errors import TactileError
from sim.gelsight.geometry import Solid
from sim.gelsight.params import Cable, GelSightParams
from sim.gelsight.sensor import GelSightSim


class MujocoGelSight:
    """The sim backend's tactile source (``sim.tactile_placeholder.TactileSource``): a
    :class:`GelSightSim` fed from a MuJoCo model/data.

    Sensor frames are the sites ``sites`` (default ``finger0_tip_center``,
    ``thumb_tip_center``); the cable
    is the flex named ``cable_flex`` (default ``cable``) (vertices ``data.flexvert_xpos``, radius
    ``model.flex_radius``); the gel thickness is read from the ``index_gel`` geom when the
    model has it (box half-height x 2). Geoms in contact with a gel geom (``gel_geoms``) at
    capture time also indent it: boxes, spheres, planes, capsules (cylinders as capsules);
    meshes and ellipsoids are ignored. :meth:`update` is cheap when no capture is due.
    """

    name = "gelsight"

    def __init__(self, params: GelSightParams | None = None, seed: int = 0,
                 cable_flex: str = "cable", sites: tuple[str, str] | None = None,
                 gel_geoms: tuple[str, str] = ("index_gel", "thumb_gel")) -> None:
        from routing.backend import TIP_FRAMES

        self._params_in = params
        self.cable_flex = cable_flex
        self.site_names: tuple[str, str] = tuple(sites) if sites is not None else TIP_FRAMES
        self.gel_geom_names = tuple(gel_geoms)
        self._gel_ids: np.ndarray = np.zeros(0, dtype=int)
        self.sim = GelSightSim(params, seed=int(seed))
        self._sites: tuple[int, int] | None = None
        self._flex: tuple[int, int, float] | None = None
        self._flex_id = -1
        self._model_id: int | None = None

    def _bind(self, model) -> None:
        try:
            sites = tuple(int(model.site(n).id) for n in self.site_names)
        except KeyError:
            raise TactileError(f"GelSight sim: the model lacks the sensor sites {self.site_names}") from None
        import mujoco  # only the backend seam needs MuJoCo's name lookup

        fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, self.cable_flex)
        if fid < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_FLEX, i) for i in range(model.nflex)]
            raise TactileError(f"GelSight sim: no flex named {self.cable_flex!r} in the model; "
                               f"valid: {', '.join(map(str, names)) if names else '(none)'}")
        self._flex = (int(model.flex_vertadr[fid]), int(model.flex_vertnum[fid]),
                      float(model.flex_radius[fid]))
        self._flex_id = int(fid)
        gel_ids = []
        for name in self.gel_geom_names:
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if gid >= 0:
                gel_ids.append(gid)
        self._gel_ids = np.array(gel_ids, dtype=int)
        if self._params_in is None and gel_ids and int(model.geom_type[gel_ids[0]]) == int(
                mujoco.mjtGeom.mjGEOM_BOX):
            thickness = float(2.0 * model.geom_size[gel_ids[0]][2])
            self.sim.params = replace(self.sim.params, gel_thickness_m=thickness)
        gt = mujoco.mjtGeom
        self._types = {int(gt.mjGEOM_BOX): "box", int(gt.mjGEOM_SPHERE): "sphere",
                       int(gt.mjGEOM_PLANE): "plane", int(gt.mjGEOM_CAPSULE): "capsule",
                       int(gt.mjGEOM_CYLINDER): "capsule"}
        self._sites = sites  # type: ignore[assignment]
        self._model_id = id(model)

    def _geometry(self, model, data) -> tuple[list[np.ndarray], list[Cable], list[Solid]]:
        poses = []
        for sid in self._sites:  # type: ignore[union-attr]
            pose = np.eye(4)
            pose[:3, :3] = data.site_xmat[sid].reshape(3, 3)
            pose[:3, 3] = data.site_xpos[sid]
            poses.append(pose)
        adr, num, radius = self._flex  # type: ignore[misc]
        cables: list[Cable] = [(data.flexvert_xpos[adr:adr + num].copy(), radius)]
        solids: list[Solid] = []
        forces = self._cable_forces_n(model, data)
        if data.ncon and self._gel_ids.size:
            geoms = np.asarray(data.contact.geom)[: data.ncon].reshape(-1, 2)
            on_gel = np.isin(geoms, self._gel_ids)
            a, b = on_gel[:, 0], on_gel[:, 1]
            g0, g1 = geoms[:, 0], geoms[:, 1]
            # the non-gel geom of every contact with exactly one gel geom (sorted, distinct)
            others = np.union1d(g1[a & ~b & (g1 >= 0)], g0[b & ~a & (g0 >= 0)]).tolist()
            for gid in others:
                kind = self._types.get(int(model.geom_type[gid]))
                if kind is None:  # meshes, ellipsoids, height fields: not rendered
                    continue
                pose = np.eye(4)
                pose[:3, :3] = data.geom_xmat[gid].reshape(3, 3)
                pose[:3, 3] = data.geom_xpos[gid]
                size = model.geom_size[gid]
                if kind == "capsule":  # capsule (cylinder approximated) along its local z
                    half = pose[:3, 2] * float(size[1])
                    cables.append((np.stack([pose[:3, 3] - half, pose[:3, 3] + half]), float(size[0])))
                else:
                    solids.append(Solid(kind, pose, (float(size[0]), float(size[1]), float(size[2]))))
        return poses, cables, solids, forces

    def _cable_forces_n(self, model, data) -> tuple[float, float] | None:
        """Normal force (N) of the cable flex on each gel geom now; None without gel geoms
        (then the renderer falls back to the geometric indentation)."""
        if self._gel_ids.size != 2:
            return None
        import mujoco

        out = [0.0, 0.0]
        if not data.ncon:
            return (0.0, 0.0)
        geoms = np.asarray(data.contact.geom)[: data.ncon].reshape(-1, 2)
        flexes = np.asarray(data.contact.flex)[: data.ncon].reshape(-1, 2)
        f6 = np.zeros(6)
        for k in (0, 1):
            gid = int(self._gel_ids[k])
            rows = np.flatnonzero(((geoms[:, 0] == gid) & (flexes[:, 1] == self._flex_id))
                                  | ((geoms[:, 1] == gid) & (flexes[:, 0] == self._flex_id)))
            for i in rows:
                mujoco.mj_contactForce(model, data, int(i), f6)
                out[k] += max(float(f6[0]), 0.0)
        return (out[0], out[1])

    def update(self, model, data, t_s: float) -> None:
        """Called after every control cycle at simulated time ``t_s`` (s)."""
        if self._model_id != id(model):
            self._bind(model)
        self.sim.step(t_s, lambda: self._geometry(model, data))

    def frames(self, model, data, t_s: float) -> tuple[TactileFrame, TactileFrame]:
        """Newest frames available at ``t_s`` (captured >= latency earlier)."""
        if self.sim._current is None:
            self.update(model, data, t_s)
        return self.sim.frames()
