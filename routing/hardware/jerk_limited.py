"""A jerk-limited follower: interpolates joint targets written at the control rate to the
FANUC controller's period without exceeding its velocity, acceleration and jerk limits
(:class:`JerkLimitedFollower`, used by :mod:`routing.hardware.fanuc_stream_motion`, which
re-exports it). Degrees, per axis.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

import numpy as np


@dataclass
class AxisLimits:
    """Per-axis limits used by the follower (deg/s, deg/s^2, deg/s^3)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def scaled(self, fraction: float) -> AxisLimits:
        return AxisLimits(self.velocity * fraction, self.acceleration * fraction,
                          self.jerk * fraction)


class JerkLimitedFollower:
    """Follows a reference with bounded velocity, acceleration and jerk (per axis, deg units).

    Two stages, each with a bound that holds exactly for the finite differences of the
    positions sent (which is what the controller checks):

    1. an acceleration-limited tracker (state ``q``, ``v``): each period it picks the velocity
       that reaches the reference as fast as possible while it can still brake at
       ``a_max_eff`` (the exact discrete-time braking curve; dead-beat near the target, so no
       chattering), clipped to ``|v| <= v_max`` and ``|dv/dt| <= a_max_eff``;
    2. a moving average of its positions over ``n`` periods. Averaging keeps the velocity and
       acceleration bounds and makes the jerk ``(a[k] - a[k-n]) / (n dt)``, at most
       ``2 a_max_eff / (n dt) <= j_max``. ``n`` is common to all axes (same delay, so the path
       shape is kept): ``a_max_eff = min(a_max, j_max window_s / 2)``,
       ``n = ceil(max(2 a_max_eff / (j_max dt)))``.

    The tracker lands on the reference one period ahead (the command is where the arm must be
    at the next period); the average lags by ``(n - 1) / 2`` periods: on a ramp the positions
    sent lag the reference by ``delay_s = (n - 3) dt / 2``.
    """

    def __init__(self, p0: np.ndarray, limits: AxisLimits, dt: float, window_s: float = 0.064):
        self.lim = limits
        self.dt = float(dt)
        jmax = np.asarray(limits.jerk, float)
        self.a_max_eff = np.minimum(limits.acceleration, jmax * window_s / 2.0)
        ratio = np.max(2.0 * self.a_max_eff / (jmax * self.dt))
        self.n = max(1, int(math.ceil(ratio - 1e-9)))
        self.q = np.array(p0, dtype=float)
        self.v = np.zeros_like(self.q)
        self._window: collections.deque[np.ndarray] = collections.deque(
            [self.q.copy()] * self.n, maxlen=self.n)
        self.p = self.q.copy()

    @property
    def delay_s(self) -> float:
        return (self.n - 3) * self.dt / 2.0

    def step(self, ref_p: np.ndarray | None, ref_v: np.ndarray | None = None) -> np.ndarray:
        """One period; returns the position to send. ``ref_p None`` brakes to a stop."""
        dt, vmax, amax = self.dt, self.lim.velocity, self.a_max_eff
        if ref_p is None:
            v_des = np.zeros_like(self.v)
        else:
            v_ref = np.zeros_like(self.v) if ref_v is None else np.clip(ref_v, -vmax, vmax)
            e = np.asarray(ref_p, float) - self.q
            x = 0.5 * amax * dt
            brake = np.sqrt(x * x + 2.0 * amax * np.abs(e)) - x
            v_des = v_ref + np.sign(e) * np.minimum(np.abs(e) / dt, brake)
        a = np.clip((v_des - self.v) / dt, -amax, amax)
        self.v = np.clip(self.v + a * dt, -vmax, vmax)
        self.q = self.q + self.v * dt
        self._window.append(self.q.copy())
        self.p = np.mean(np.array(self._window), axis=0)
        return self.p.copy()

    def at_rest(self, tol: float = 1e-9) -> bool:
        """Tracker stopped and the averaging window flat: the positions sent no longer change."""
        w = np.array(self._window)
        return bool(np.all(np.abs(self.v) < tol) and np.all(np.ptp(w, axis=0) < tol))

