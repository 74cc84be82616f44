"""THE placeholder of the simulated tactile sensors: flat, contact-free background frames.

Until the GelSight simulation (``sim/gelsight/``) is wired in, :class:`PlaceholderTactile`
returns, for both sensors, a (240, 320) float32 depth image of zeros (no indentation
anywhere) and no markers, stamped with the current simulated time. It ignores contacts:
tactile skills see "no good contact" with it.

The seam: the backend calls a :class:`TactileSource` only, through two methods,
``update(model, data, t_s)`` after every control cycle and ``frames(model, data, t_s)``
when a skill asks for tactile data. A GelSight simulation implements the same two methods
and is selected with ``sim.backend.create(tactile=...)``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import mujoco
import numpy as np

from routing.backend import TACTILE_SHAPE, TIP_FRAMES, TactileFrame


@runtime_checkable
class TactileSource(Protocol):
    """What the sim backend calls to get tactile frames of sensor 0 (index), 1 (thumb)."""

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float) -> None:
        """Called after every control cycle at simulated time ``t_s`` (s)."""
        ...

    def frames(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float
               ) -> tuple[TactileFrame, TactileFrame]:
        """Newest frames of sensor 0 and sensor 1 at simulated time ``t_s`` (s)."""
        ...


def sensor_poses_w(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """4x4 poses in W of the two sensor frames (sites ``finger0_tip_center``,
    ``thumb_tip_center``): gel surface at z = 0, z out of the gel."""
    out = []
    for name in TIP_FRAMES:
        sid = model.site(name).id
        pose = np.eye(4)
        pose[:3, :3] = data.site_xmat[sid].reshape(3, 3)
        pose[:3, 3] = data.site_xpos[sid]
        out.append(pose)
    return out[0], out[1]


class PlaceholderTactile:
    """Flat-background depth frames (all zeros), no markers. See the module docstring."""

    name = "placeholder"

    def __init__(self) -> None:
        self._zero = np.zeros(TACTILE_SHAPE, dtype=np.float32)
        self._zero.setflags(write=False)

    def update(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float) -> None:
        """Nothing to do: the placeholder has no state."""

    def frames(self, model: mujoco.MjModel, data: mujoco.MjData, t_s: float
               ) -> tuple[TactileFrame, TactileFrame]:
        """Two contact-free frames stamped ``t_s``."""
        return (TactileFrame(sensor=0, depth=self._zero, stamp_s=float(t_s)),
                TactileFrame(sensor=1, depth=self._zero, stamp_s=float(t_s)))
