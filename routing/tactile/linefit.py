"""3-D line (cable axis) fit to the contact points of two sensors: paper eq. (3), and PCA.

Variables Theta = (psi, xi, r, delta_p): direction psi, point xi, radius r and the
correction delta_p of sensor 1's position in sensor 0's frame. Cost

    1/(2n) sum_i (d_i - r)^2 + 1/2 Theta^T W_r Theta,
    d_i = ||(o_i - xi) x psi|| / ||psi||,  o_i = p_i (+ delta_p for sensor 1's points),

subject to ||psi||^2 = 1 and xi_x = mean x of the points, with bounds. The residual term is
the mean (not the sum) so that W_r does not depend on the number of points, i.e. on the
image resolution or the point stride. Internally everything is in millimetres (well
conditioned for SLSQP); the public results are in metres.

Fixed geometric bounds (not tunables): psi_x in [0.5, 1] (the cable crosses the pad within
60 deg of its x axis, which also fixes the sign of psi), psi_z in [-0.2, 0.2] (the cable
lies between two nearly parallel pads, tilt <= 11.5 deg), xi_y and xi_z inside the
bounding box of the points (the axis runs between the pads), 0 <= r <= max_radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from scipy.linalg import lapack
from scipy.optimize import fmin_slsqp

from routing.errors import TactileError
from routing.tactile.params import TactileParams

N_THETA = 10  # psi(3), xi(3), r, delta_p(3)


@dataclass(frozen=True)
class LineFit:
    """Result of the eq. (3) fit, sensor 0's frame, metres."""

    axis: np.ndarray          # (3,) unit direction, axis_x > 0
    point: np.ndarray         # (3,) point on the axis (xi), m
    radius_m: float
    delta_p_m: np.ndarray     # (3,) correction of sensor 1's position, m
    cost: float
    n_iter: int
    success: bool
    message: str
    theta_mm: np.ndarray      # raw solution (mm units), for warm starts
    precond: np.ndarray | None = None  # whitening matrix used (10, 9): theta = theta0 + M z


def _homogeneous_mm(points0: np.ndarray, points1: np.ndarray, scale: float) -> np.ndarray:
    """(5, n) columns (x, y, z, 1, s) of both sensors' points times ``scale``; s = 1 for sensor 1."""
    n0 = points0.shape[0]
    q = np.empty((5, n0 + points1.shape[0]))
    np.multiply(points0.T, scale, out=q[0:3, :n0])
    np.multiply(points1.T, scale, out=q[0:3, n0:])
    q[3] = 1.0
    q[4, :n0] = 0.0
    q[4, n0:] = 1.0
    return q


def _perpendicular_map(theta: np.ndarray) -> np.ndarray:
    """(6, 5) map T with T @ (x, y, z, 1, s)_i = (w_i, -t_i, -1, s_i) for the axis ``theta``.

    v_i = o_i - xi = [I | -xi | delta_p] (x, y, z, 1, s)_i; w_i = (I - psi psi^T / |psi|^2) v_i
    is the perpendicular from the axis to o_i and t_i = psi . v_i / |psi|^2. The last three
    rows are the factors (-t, -1, s) of the residual derivatives (see :func:`_residuals`).
    Built from Python floats: ten numbers, cheaper than numpy calls on tiny arrays.
    """
    px, py, pz, xx, xy, xz, _, dx, dy, dz = theta.tolist()
    k = 1.0 / (px * px + py * py + pz * pz)
    ax, ay, az = px * k, py * k, pz * k
    p00, p01, p02 = 1.0 - px * ax, -px * ay, -px * az
    p11, p12, p22 = 1.0 - py * ay, -py * az, 1.0 - pz * az
    return np.array([
        [p00, p01, p02, -(p00 * xx + p01 * xy + p02 * xz), p00 * dx + p01 * dy + p02 * dz],
        [p01, p11, p12, -(p01 * xx + p11 * xy + p12 * xz), p01 * dx + p11 * dy + p12 * dz],
        [p02, p12, p22, -(p02 * xx + p12 * xy + p22 * xz), p02 * dx + p12 * dy + p22 * dz],
        [-ax, -ay, -az, ax * xx + ay * xy + az * xz, -(ax * dx + ay * dy + az * dz)],
        [0.0, 0.0, 0.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ])


def _residuals(theta: np.ndarray, q_pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows (w, -t, -1, s) as (6, n), d, e = d - r) for ``q_pts`` from :func:`_homogeneous_mm`.

    d_i = |w_i| is the distance of o_i from the axis (the paper's |(o_i - xi) x psi| / |psi|).
    Its derivatives are dd/dpsi = -t w / d, dd/dxi = -w / d and dd/ddelta_p = s w / d: the
    perpendicular direction times the rows (-t, -1, s).
    """
    big = _perpendicular_map(theta) @ q_pts
    w = big[0:3]
    d = np.sqrt(np.einsum("ij,ij->j", w, w))
    d += 1e-12
    return big, d, d - theta[6]


def _reg10(params: TactileParams) -> np.ndarray:
    """Diagonal of W_r over theta (psi, xi, r, delta_p), 1/mm^2."""
    wa, wr, wd = params.w_axis, params.w_radius, params.w_delta_p
    return np.array([0.0, wa, wa, 0.0, 0.0, 0.0, wr, wd, wd, wd])


_PARAM_CACHE: dict[int, tuple] = {}


def _fit_constants(params: TactileParams) -> tuple:
    """(params, reg10, reg9, diagonal added to H, delta_p bounds mm, max radius mm), cached.

    The cache holds the parameter object itself, so an id is never reused while cached.
    """
    hit = _PARAM_CACHE.get(id(params))
    if hit is not None and hit[0] is params:
        return hit
    reg10 = _reg10(params)
    reg9 = reg10[_FREE]
    bx, by, bz = (b * 1e3 for b in params.delta_p_bounds_m)
    hit = (params, reg10, reg9, np.diag(reg9 + 1e-8), (bx, by, bz), params.max_radius_m * 1e3)
    if len(_PARAM_CACHE) >= 8:
        _PARAM_CACHE.clear()
    _PARAM_CACHE[id(params)] = hit
    return hit


#: theta indices of the (psi, xi, delta_p) derivatives, in the order of ``sums.T.ravel()``.
_NOT_R = np.array([0, 1, 2, 3, 4, 5, 7, 8, 9])


def _cost_and_grad(theta: np.ndarray, q_pts: np.ndarray, reg10: np.ndarray) -> tuple[float, np.ndarray]:
    """Cost of eq. (3) and its analytic gradient at ``theta`` (mm units, ``q_pts`` (5, n))."""
    big, d, e = _residuals(theta, q_pts)
    n = e.size
    q = e / d
    q *= 1.0 / n
    sums = big[0:3] @ (big[3:6] * q).T    # [k, j]: sum_i q_i w_ki (-t, -1, s)_ji
    g = reg10 * theta
    g[_NOT_R] += sums.T.ravel()
    g[6] -= float(e.sum()) / n
    cost = 0.5 * (float(e @ e) / n + float(reg10 @ (theta * theta)))
    return cost, g


def line_fit_cost(theta_mm: np.ndarray, points0_mm: np.ndarray, points1_mm: np.ndarray,
                  params: TactileParams) -> tuple[float, np.ndarray]:
    """Cost of eq. (3) and its analytic gradient at ``theta_mm`` (mm units); for tests."""
    q_pts = _homogeneous_mm(np.asarray(points0_mm, float).reshape(-1, 3),
                            np.asarray(points1_mm, float).reshape(-1, 3), 1.0)
    return _cost_and_grad(np.asarray(theta_mm, dtype=float), q_pts, _reg10(params))


def initial_theta_mm(points0_mm: np.ndarray, points1_mm: np.ndarray) -> np.ndarray:
    """A cold start: axis along x, through the points' centroid, radius half the z span."""
    pts = np.vstack([points0_mm, points1_mm])
    c = pts.mean(axis=0)
    zspan = float(np.ptp(pts[:, 2])) if pts.shape[0] else 0.0
    theta = np.zeros(N_THETA)
    theta[0] = 1.0
    theta[3:6] = c
    theta[5] = 0.5 * (pts[:, 2].min() + pts[:, 2].max())
    theta[6] = max(0.5 * zspan, 0.1)
    return theta


#: Variables solved for: all but xi_x, which eq. (3) fixes at the points' mean x (the
#: constraint is eliminated exactly rather than passed to SLSQP as an equality).
_FREE = np.array([0, 1, 2, 4, 5, 6, 7, 8, 9])
#: theta = theta0 + _SELECT @ theta_free_step: the free variables into the full vector.
_SELECT = np.eye(N_THETA)[:, _FREE]
#: At most this many Gauss-Newton steps move a warm start before SLSQP; they stop once
#: the decrease they predict is below GN_STOP_FTOL times SLSQP's tolerance on the cost.
GN_PREDICTOR_STEPS = 4
GN_STOP_FTOL = 0.3
# Rows of the (10, n) Jacobian built in _gauss_newton_model: (w/d)_k * (-t, -1, s) for
# k = x, y, z, i.e. d/d(psi_x, xi_x, dp_x, psi_y, xi_y, dp_y, psi_z, xi_z, dp_z), then r.
# _GN_ROWS picks them in the order of _FREE.
_GN_ROWS = np.array([0, 3, 6, 4, 7, 9, 2, 5, 8])
_GN_IX = np.ix_(_GN_ROWS, _GN_ROWS)
# Bound rows: theta[_LO_IDX] >= lo and theta[_HI_IDX] <= hi are the finite bounds.
_LO_IDX = np.array([0, 2, 4, 5, 6, 7, 8, 9])
_HI_IDX = np.array([2, 4, 5, 6, 7, 8, 9])
#: (15, 10): _BOUND_ROWS @ theta >= (lo[_LO_IDX], -hi[_HI_IDX]) is the box.
_BOUND_ROWS = np.vstack([np.eye(N_THETA)[_LO_IDX], -np.eye(N_THETA)[_HI_IDX]])


def _gauss_newton_model(theta: np.ndarray, q_pts: np.ndarray, reg9: np.ndarray, h_add: np.ndarray,
                        ) -> tuple[np.ndarray, np.ndarray, float]:
    """(H, g, f) at ``theta`` over the free variables ``_FREE``: Gauss-Newton Hessian, gradient, cost.

    H = J^T J / n + ``h_add`` (W_r and 1e-8 on the diagonal) + c c^T with c = (2 psi, 0)
    the normal of ||psi||^2 = 1 (so that H is positive definite along the direction the
    constraint fixes), J the Jacobian of the residuals e_i = d_i - r; g = J^T e / n + W_r
    theta is the exact gradient and f the cost. Millimetres.
    """
    big, d, e = _residuals(theta, q_pts)
    n = e.size
    x = np.empty((10, n))
    np.multiply((big[0:3] / d)[:, None, :], big[None, 3:6, :], out=x[0:9].reshape(3, 3, n))
    x[9] = -1.0
    h = (x @ x.T)[_GN_IX]
    h *= 1.0 / n
    h += h_add
    c = theta[0:3] * 2.0
    h[0:3, 0:3] += c[:, None] * c
    th9 = theta[_FREE]
    g = (x @ e)[_GN_ROWS]
    g *= 1.0 / n
    g += reg9 * th9
    f = 0.5 * (float(e @ e) / n + float(reg9 @ (th9 * th9)))
    return h, g, f


def _cholesky(h: np.ndarray) -> np.ndarray | None:
    """Lower Cholesky factor of a symmetric positive definite matrix, None if it is not (LAPACK)."""
    low, info = lapack.dpotrf(h, lower=1, clean=1)
    return low if info == 0 else None


def fit_line(points0_m: np.ndarray, points1_m: np.ndarray, params: TactileParams,
             theta0_mm: np.ndarray | None = None, max_iter: int = 100,
             precondition: bool = True, ftol: float = 1e-6) -> LineFit:
    """Solve eq. (3) by SLSQP with the analytic gradient.

    ``points0_m`` (N0, 3) and ``points1_m`` (N1, 3) are contact points in sensor 0's frame
    (sensor 1's already moved by the hand-FK pose); either may be empty but not both.
    ``theta0_mm`` warm-starts (e.g. the previous frame's ``theta_mm``): the previous line is
    slid along itself to x = mean x and moved by up to ``GN_PREDICTOR_STEPS`` projected
    Gauss-Newton steps. ``precondition`` solves in Gauss-Newton-whitened variables (same
    optimum, far fewer iterations). ``ftol`` is SLSQP's tolerance on the cost (mm^2).
    """
    p0 = np.asarray(points0_m, dtype=float).reshape(-1, 3)
    p1 = np.asarray(points1_m, dtype=float).reshape(-1, 3)
    n = p0.shape[0] + p1.shape[0]
    if n < 3:
        raise TactileError(f"fit_line: {n} contact points, needs at least 3")
    q_pts = _homogeneous_mm(p0, p1, 1e3)
    xyz = q_pts[0:3]
    mean_x = float(xyz[0].sum()) / n
    _, ymin, zmin = xyz.min(axis=1).tolist()
    _, ymax, zmax = xyz.max(axis=1).tolist()
    _, reg10, reg9, h_add, (bx, by, bz), r_max = _fit_constants(params)
    # psi_x <= 1 and |psi_y| <= 1 follow from ||psi|| = 1; as explicit bounds they would be
    # active at psi = (1, 0, 0) and stall the SQP step there.
    lo = np.array([0.5, -np.inf, -0.2, -np.inf, ymin, zmin, 0.0, -bx, -by, 0.0])
    hi = np.array([np.inf, np.inf, 0.2, np.inf, ymax, zmax, r_max, bx, by, bz])
    # the finite bounds as _BOUND_ROWS @ theta >= limits: (lo[_LO_IDX], -hi[_HI_IDX])
    limits = np.array([0.5, -0.2, ymin, zmin, 0.0, -bx, -by, 0.0,
                       -0.2, -ymax, -zmax, -r_max, -bx, -by, -bz])
    if theta0_mm is None:
        theta0 = initial_theta_mm(p0 * 1e3, p1 * 1e3)
    else:
        theta0 = np.array(theta0_mm, dtype=float)
        if theta0[0] > 1e-6:  # the same line, through its point at x = mean x
            theta0[3:6] += (mean_x - theta0[3]) / theta0[0] * theta0[0:3]
    theta0 = np.minimum(np.maximum(theta0, lo), hi)
    theta0[3] = mean_x
    low = None
    f0 = g0 = None
    if precondition:
        h, g0, f0 = _gauss_newton_model(theta0, q_pts, reg9, h_add)
        low = _cholesky(h)
        lo9, hi9 = lo[_FREE], hi[_FREE]
        # Gauss-Newton steps with the Hessian of the start kept fixed (a chord method: the
        # warm start is close, so H barely changes; each step costs one gradient)
        for _ in range(GN_PREDICTOR_STEPS if theta0_mm is not None and low is not None else 0):
            step = lapack.dpotrs(low, g0, lower=1)[0]
            np.negative(step, out=step)
            th9 = theta0[_FREE]
            on_lo, on_hi = th9 <= lo9, th9 >= hi9
            if on_lo.any() or on_hi.any():
                # variables on a bound the step pushes against stay there (projected Newton)
                stuck = (on_lo & (step < 0.0)) | (on_hi & (step > 0.0))
                if stuck.all():
                    break
                if stuck.any():
                    free = ~stuck
                    step = np.zeros(9)
                    step[free] = -np.linalg.solve(h[np.ix_(free, free)], g0[free])
            decrease = -0.5 * float(g0 @ step)   # predicted by the quadratic model
            # converged (SLSQP then stops at its first iteration), or a step predicting more
            # than half the cost (a trust-region guard): not taken
            if not GN_STOP_FTOL * ftol <= decrease < 0.5 * f0:
                break
            t = theta0 + _SELECT @ step
            t[0:3] *= 1.0 / math.sqrt(float(t[0:3] @ t[0:3]))
            t = np.minimum(np.maximum(t, lo), hi)
            f_t, g_t = _cost_and_grad(t, q_pts, reg10)
            if not f_t < f0:                   # no decrease: keep the previous point
                break
            theta0, g0, f0 = t, g_t[_FREE], f_t
    m = np.zeros((N_THETA, 9))
    grad0 = None
    if low is not None:
        l_inv = lapack.dtrtri(low, lower=1)[0]
        m[_FREE] = l_inv.T                    # M = L^-T: M^T H M = I
        grad0 = l_inv @ g0                    # the model's exact gradient at z = 0
    else:
        m[_FREE] = np.eye(9)
    # the box as linear inequalities in z: _BOUND_ROWS (theta0 + M z) >= limits
    a_ineq = _BOUND_ROWS @ m
    b_ineq = limits - _BOUND_ROWS @ theta0
    mt = np.ascontiguousarray(m.T)

    # fmin_slsqp (SciPy's public SLSQP entry point without minimize()'s option handling)
    # asks for the cost and the gradient separately, at the same points: one evaluation
    # serves both
    memo: list = [None, 0.0, None]            # z bytes, cost, gradient

    def fun(z: np.ndarray) -> float:
        if grad0 is not None and not z.any():
            c, g = f0, grad0
        else:
            c, g10 = _cost_and_grad(theta0 + m @ z, q_pts, reg10)
            g = mt @ g10
        memo[0], memo[1], memo[2] = z.tobytes(), c, g
        return cast(float, c)

    def fprime(z: np.ndarray) -> np.ndarray:
        if memo[0] != z.tobytes():
            fun(z)
        return memo[2].copy()

    m_psi = m[0:3]
    psi0 = theta0[0:3]
    # values at the start z = 0, where SLSQP evaluates most (often only there)
    eq_0 = np.array([float(psi0 @ psi0) - 1.0])
    eq_jac_0 = ((2.0 * psi0) @ m_psi)[None, :]
    ineq_0 = -b_ineq

    def eq(z: np.ndarray) -> np.ndarray:
        if not z.any():
            return eq_0.copy()
        psi = psi0 + m_psi @ z
        return np.array([psi @ psi - 1.0])

    def eq_jac(z: np.ndarray) -> np.ndarray:
        if not z.any():
            return eq_jac_0.copy()
        return ((2.0 * (psi0 + m_psi @ z)) @ m_psi)[None, :]

    def ineq(z: np.ndarray) -> np.ndarray:
        if not z.any():
            return ineq_0.copy()
        return a_ineq @ z - b_ineq

    z, cost, n_iter, mode, message = fmin_slsqp(
        fun, np.zeros(9), f_eqcons=eq, fprime_eqcons=eq_jac, f_ieqcons=ineq,
        fprime_ieqcons=lambda z: a_ineq, fprime=fprime, iter=max_iter, acc=ftol, iprint=0,
        full_output=True)
    theta = np.minimum(np.maximum(theta0 + m @ z, lo), hi)
    psi = theta[0:3] * (1.0 / math.sqrt(float(theta[0:3] @ theta[0:3])))
    if psi[0] < 0:
        psi = -psi
    return LineFit(axis=psi, point=theta[3:6] * 1e-3, radius_m=float(theta[6]) * 1e-3,
                   delta_p_m=theta[7:10] * 1e-3, cost=float(cost), n_iter=int(n_iter),
                   success=mode == 0, message=str(message), theta_mm=theta, precond=m)


def pca_line(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """3-D PCA baseline (paper Fig. 5(c)): (unit axis with axis_x > 0, centroid m, eigenvalues m^2).

    The principal direction of all contact points. With the two sensors' points on opposite
    sides of the cable this line minimises the distances to the points themselves, not their
    spread about a common radius, which is why the paper does not use it.
    """
    pts = np.asarray(points_m, dtype=float).reshape(-1, 3)
    c = pts.mean(axis=0)
    cov = np.cov((pts - c).T)
    evals, evecs = np.linalg.eigh(cov)
    order = np.argsort(evals)[::-1]
    axis = evecs[:, order[0]]
    if axis[0] < 0:
        axis = -axis
    return axis, c, evals[order]


def elongation(points: np.ndarray) -> float:
    """Ratio of the largest to the second PCA eigenvalue of (N, 3) points (0 if < 3 points).

    The eigenvalues of the 3x3 scatter matrix in closed form (trigonometric solution of
    the characteristic cubic), on Python floats.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if pts.shape[0] < 3:
        return 0.0
    c = pts - pts.sum(axis=0) / pts.shape[0]
    (a00, a01, a02), (_, a11, a12), (_, _, a22) = (c.T @ c).tolist()
    ev = _sym3_eigenvalues(a00, a11, a22, a01, a02, a12)
    return float(ev[2] / ev[1]) if ev[1] > 0 else float("inf")


def _sym3_eigenvalues(a00: float, a11: float, a22: float, a01: float, a02: float, a12: float,
                      ) -> tuple[float, float, float]:
    """Ascending eigenvalues of a symmetric 3x3 matrix (closed form)."""
    off = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p = math.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * off) / 6.0)
    if p == 0.0:
        return q, q, q
    # det(B / p) / 2 = cos(3 phi)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02))
    half = max(-1.0, min(1.0, det / (2.0 * p * p * p)))
    phi = math.acos(half) / 3.0
    big = q + 2.0 * p * math.cos(phi)
    small = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return small, 3.0 * q - big - small, big
