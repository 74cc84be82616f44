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

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from routing.errors import TactileError
from routing.tactile.params import TactileParams

N_THETA = 10  # psi(3), xi(3), r, delta_p(3)
GN_PREDICTOR_STEPS = 1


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
    precond: np.ndarray | None = None  # whitening matrix used (10, 10)


def _cost_and_grad(theta: np.ndarray, pts_t: np.ndarray, n0: int, params: TactileParams,
                   ) -> tuple[float, np.ndarray]:
    """Cost of eq. (3) and its gradient; ``pts_t`` is (3, n) in mm, sensor 1's from column n0.

    Uses d_i^2 = |v_i|^2 - (v_i . psi)^2 / |psi|^2 with v_i = o_i - xi, which equals the
    cross-product form of the paper; w_i = v_i - (v_i . psi) psi / |psi|^2 is the
    perpendicular from the axis, and dd/dv = w/d, dd/dpsi = -(v . psi) w / (|psi|^2 d).
    """
    psi = theta[0:3]
    r = theta[6]
    dp = theta[7:10]
    n = pts_t.shape[1]
    v = pts_t - theta[3:6, None]
    if n0 < n:
        v[:, n0:] += dp[:, None]
    pp = float(psi @ psi)
    vp = psi @ v
    t = vp / pp
    w = v - psi[:, None] * t
    d = np.sqrt(np.einsum("ij,ij->j", w, w)) + 1e-12
    e = d - r
    cost = 0.5 * float(e @ e) / n
    py, pz = psi[1], psi[2]
    cost += 0.5 * (params.w_radius * r * r + params.w_axis * (py * py + pz * pz)
                   + params.w_delta_p * float(dp @ dp))
    q = e / (n * d)
    wq = w @ q
    g = np.empty(N_THETA)
    g[0:3] = -(w @ (q * t))
    g[1] += params.w_axis * py
    g[2] += params.w_axis * pz
    g[3:6] = -wq
    g[6] = -float(e.sum()) / n + params.w_radius * r
    g[7:10] = (w[:, n0:] @ q[n0:]) if n0 < n else 0.0
    g[7:10] += params.w_delta_p * dp
    return cost, g


def line_fit_cost(theta_mm: np.ndarray, points0_mm: np.ndarray, points1_mm: np.ndarray,
                  params: TactileParams) -> tuple[float, np.ndarray]:
    """Cost of eq. (3) and its analytic gradient at ``theta_mm`` (mm units); for tests."""
    pts_t = np.ascontiguousarray(np.vstack([points0_mm, points1_mm]).T)
    return _cost_and_grad(np.asarray(theta_mm, dtype=float), pts_t, points0_mm.shape[0], params)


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


def _jacobian(theta: np.ndarray, pts_t: np.ndarray, n0: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 10) Jacobian of the residuals e_i = d_i - r w.r.t. theta, and e (mm units)."""
    psi = theta[0:3]
    n = pts_t.shape[1]
    v = pts_t - theta[3:6, None]
    if n0 < n:
        v[:, n0:] += theta[7:10, None]
    t = (psi @ v) / float(psi @ psi)
    w = v - psi[:, None] * t
    d = np.sqrt(np.einsum("ij,ij->j", w, w)) + 1e-12
    wd = (w / d).T
    jac = np.zeros((n, N_THETA))
    jac[:, 0:3] = -wd * t[:, None]
    jac[:, 3:6] = -wd
    jac[:, 6] = -1.0
    jac[n0:, 7:10] = wd[n0:]
    return jac, d - theta[6]


def _gauss_newton_model(theta: np.ndarray, pts_t: np.ndarray, n0: int, params: TactileParams,
                        ) -> tuple[np.ndarray, np.ndarray, float]:
    """(M, z_step, f0): whitening M with M^T H M ~ I, the Gauss-Newton step in z, the cost.

    H is the Gauss-Newton Hessian of the cost plus the outer products of the constraint
    normals. SLSQP starts its quasi-Newton Hessian from the identity at every call;
    solving for z with theta = theta0 + M z makes that start nearly exact, so a warm-started
    fit converges in a few iterations instead of tens (the r / xi_z / delta_z valley is
    flat). ``z_step = -M^T grad`` is the Gauss-Newton step in those variables.
    """
    jac, e = _jacobian(theta, pts_t, n0)
    n = pts_t.shape[1]
    h = jac.T @ jac / n
    reg = np.zeros(N_THETA)
    reg[6] = params.w_radius
    reg[1] = reg[2] = params.w_axis
    reg[7:10] = params.w_delta_p
    h[np.diag_indices(N_THETA)] += reg + 1e-8
    grad = jac.T @ e / n + reg * theta
    f0 = 0.5 * float(e @ e) / n + 0.5 * float(reg @ (theta * theta))
    g1 = np.zeros(N_THETA)
    g1[0:3] = 2.0 * theta[0:3]
    h += np.outer(g1, g1)
    h[3, 3] += 1.0
    try:
        low = np.linalg.cholesky(h)
    except np.linalg.LinAlgError:
        return np.eye(N_THETA), np.zeros(N_THETA), f0
    m = np.linalg.inv(low).T
    return m, -(m.T @ grad), f0


def fit_line(points0_m: np.ndarray, points1_m: np.ndarray, params: TactileParams,
             theta0_mm: np.ndarray | None = None, max_iter: int = 100,
             precondition: bool | np.ndarray = True, ftol: float = 1e-6) -> LineFit:
    """Solve eq. (3) by SLSQP with the analytic gradient.

    ``points0_m`` (N0, 3) and ``points1_m`` (N1, 3) are contact points in sensor 0's frame
    (sensor 1's already moved by the hand-FK pose); either may be empty but not both.
    ``theta0_mm`` warm-starts (e.g. the previous frame's ``theta_mm``). ``precondition``
    solves in Gauss-Newton-whitened variables (same optimum, far fewer iterations); an
    array passes the whitening matrix of a previous fit (``LineFit.precond``) to reuse.
    """
    p0 = np.asarray(points0_m, dtype=float).reshape(-1, 3) * 1e3
    p1 = np.asarray(points1_m, dtype=float).reshape(-1, 3) * 1e3
    pts = np.vstack([p0, p1])
    n0 = p0.shape[0]
    if pts.shape[0] < 3:
        raise TactileError(f"fit_line: {pts.shape[0]} contact points, needs at least 3")
    mean_x = float(pts[:, 0].mean())
    bx, by, bz = (b * 1e3 for b in params.delta_p_bounds_m)
    # psi_x <= 1 and |psi_y| <= 1 follow from ||psi|| = 1; as explicit bounds they would be
    # active at psi = (1, 0, 0) and stall the SQP step there.
    lo = np.array([0.5, -np.inf, -0.2, -np.inf, pts[:, 1].min(), pts[:, 2].min(), 0.0, -bx, -by, 0.0])
    hi = np.array([np.inf, np.inf, 0.2, np.inf, pts[:, 1].max(), pts[:, 2].max(),
                   params.max_radius_m * 1e3, bx, by, bz])
    theta0 = initial_theta_mm(p0, p1) if theta0_mm is None else np.asarray(theta0_mm, dtype=float)
    theta0 = np.clip(theta0, lo, hi)
    theta0[3] = mean_x
    pts_t = np.ascontiguousarray(pts.T)
    if isinstance(precondition, np.ndarray):
        m = precondition
    elif precondition:
        m, z_step, f0 = _gauss_newton_model(theta0, pts_t, n0, params)
        # Gauss-Newton predictor from the warm start, projected onto the constraints;
        # taken only when the model predicts a modest decrease (a trust-region guard).
        for _ in range(GN_PREDICTOR_STEPS if theta0_mm is not None else 0):
            if not 0.5 * float(z_step @ z_step) < 0.5 * f0:
                break
            t = theta0 + m @ z_step
            t[0:3] /= np.linalg.norm(t[0:3])
            t[3] = mean_x
            theta0 = np.clip(t, lo, hi)
            m, z_step, f0 = _gauss_newton_model(theta0, pts_t, n0, params)
    else:
        m = np.eye(N_THETA)
    has_lo = np.flatnonzero(np.isfinite(lo))
    has_hi = np.flatnonzero(np.isfinite(hi))
    a_ineq = np.vstack([m[has_lo], -m[has_hi]])
    b_ineq = np.concatenate([lo[has_lo] - theta0[has_lo], theta0[has_hi] - hi[has_hi]])

    def fun(z: np.ndarray) -> tuple[float, np.ndarray]:
        c, g = _cost_and_grad(theta0 + m @ z, pts_t, n0, params)
        return c, m.T @ g

    m_top = m[0:4]
    t_top = theta0[0:4]
    eq_j = np.empty((2, N_THETA))
    eq_j[1] = m[3]                       # d(xi_x)/dz

    def eq(z: np.ndarray) -> np.ndarray:
        t = t_top + m_top @ z
        return np.array([t[0:3] @ t[0:3] - 1.0, t[3] - mean_x])

    def eq_jac(z: np.ndarray) -> np.ndarray:
        psi = t_top[0:3] + m_top[0:3] @ z
        eq_j[0] = (2.0 * psi) @ m_top[0:3]
        return eq_j

    def ineq(z: np.ndarray) -> np.ndarray:
        return a_ineq @ z - b_ineq

    constraints = (
        {"type": "eq", "fun": eq, "jac": eq_jac},
        {"type": "ineq", "fun": ineq, "jac": lambda z: a_ineq},
    )
    res = minimize(fun, np.zeros(N_THETA), jac=True, method="SLSQP", constraints=constraints,
                   options={"ftol": ftol, "maxiter": max_iter})
    theta = np.clip(theta0 + m @ np.asarray(res.x, dtype=float), lo, hi)
    psi = theta[0:3] / np.linalg.norm(theta[0:3])
    if psi[0] < 0:
        psi = -psi
    return LineFit(axis=psi, point=theta[3:6] * 1e-3, radius_m=float(theta[6]) * 1e-3,
                   delta_p_m=theta[7:10] * 1e-3, cost=float(res.fun), n_iter=int(res.nit),
                   success=bool(res.success), message=str(res.message), theta_mm=theta, precond=m)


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
    """Ratio of the largest to the second PCA eigenvalue of (N, 3) points (0 if < 3 points)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if pts.shape[0] < 3:
        return 0.0
    c = pts - pts.mean(axis=0)
    ev = np.linalg.eigvalsh(c.T @ c)
    return float(ev[2] / ev[1]) if ev[1] > 0 else float("inf")
