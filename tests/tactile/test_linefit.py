"""Eq. (3) line fit: gradient, equivalence with the paper's cost, recovery, PCA baseline."""

from __future__ import annotations

import numpy as np
import pytest

from routing.tactile.evaluate import axis_angle_deg
from routing.tactile.linefit import elongation, fit_line, line_fit_cost, pca_line
from routing.tactile.params import TactileParams

PRM = TactileParams()


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, axis)
    side /= np.linalg.norm(side)
    return side, np.cross(axis, side)


def cylinder_points(axis, point, radius, t0, t1, top: bool, rng, n=300, half_angle_deg=25.0, noise=2e-5):
    """Points (m) on a cylinder patch facing -z (sensor 0) or +z (sensor 1)."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    side, up = _frame(axis)
    t = rng.uniform(t0, t1, n)
    phi = np.radians(rng.uniform(-half_angle_deg, half_angle_deg, n))
    normal = (1 if top else -1) * np.cos(phi)[:, None] * up + np.sin(phi)[:, None] * side
    return np.asarray(point) + t[:, None] * axis + radius * normal + noise * rng.standard_normal((n, 3))


AXIS = np.array([np.cos(np.radians(15)), np.sin(np.radians(15)), 0.03])
AXIS = AXIS / np.linalg.norm(AXIS)
POINT = np.array([0.0, 0.0008, 0.0022])
R = 0.0023


def test_analytic_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng) * 1e3
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng) * 1e3
    theta = np.array([0.97, 0.2, 0.05, 0.1, 0.7, 2.0, 2.1, 0.1, -0.2, 0.3])
    c, g = line_fit_cost(theta, p0, p1, PRM)
    num = np.zeros_like(theta)
    for i in range(theta.size):
        h = np.zeros_like(theta)
        h[i] = 1e-6
        num[i] = (line_fit_cost(theta + h, p0, p1, PRM)[0] - line_fit_cost(theta - h, p0, p1, PRM)[0]) / 2e-6
    assert np.allclose(g, num, atol=1e-7, rtol=1e-5)


def test_cost_equals_the_papers_cross_product_form():
    rng = np.random.default_rng(1)
    p0 = rng.normal(size=(50, 3))
    p1 = rng.normal(size=(40, 3))
    theta = np.array([0.9, 0.3, -0.1, 0.2, -0.1, 0.4, 1.3, 0.05, 0.1, 0.2])
    psi, xi, r, dp = theta[0:3], theta[3:6], theta[6], theta[7:10]
    o = np.vstack([p0, p1 + dp])
    d = np.linalg.norm(np.cross(o - xi, psi), axis=1) / np.linalg.norm(psi)
    reg = PRM.w_radius * r**2 + PRM.w_axis * (psi[1] ** 2 + psi[2] ** 2) + PRM.w_delta_p * dp @ dp
    expected = 0.5 * np.mean((d - r) ** 2) + 0.5 * reg
    assert line_fit_cost(theta, p0, p1, PRM)[0] == pytest.approx(expected, rel=1e-12)


def test_fit_recovers_axis_radius_and_sensor_offset():
    """Without regularisation the optimum is the true cylinder (r and delta_z are separated
    only by the curvature of the patches, which is what W_r trades off on real data)."""
    rng = np.random.default_rng(2)
    delta_true = np.array([0.0, 0.0004, 0.0005])  # FK error of sensor 1
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng) - delta_true
    fit = fit_line(p0, p1, TactileParams(w_radius=0.0, w_axis=0.0, w_delta_p=1e-6), ftol=1e-12)
    assert fit.success
    assert axis_angle_deg(fit.axis, AXIS) < 0.3
    assert fit.radius_m == pytest.approx(R, abs=5e-5)
    # delta_p across the axis is observable; along the axis it is not (regularised to ~0)
    side, up = _frame(AXIS)
    assert fit.delta_p_m @ side == pytest.approx(delta_true @ side, abs=5e-5)
    assert fit.delta_p_m @ up == pytest.approx(delta_true @ up, abs=5e-5)
    assert abs(fit.delta_p_m @ AXIS) < 2e-4
    # constraints hold
    assert np.linalg.norm(fit.theta_mm[0:3]) == pytest.approx(1.0, abs=1e-6)
    assert fit.point[0] == pytest.approx(np.vstack([p0, p1])[:, 0].mean(), abs=1e-9)


def test_default_regularisation_shrinks_radius_but_keeps_the_axis():
    rng = np.random.default_rng(2)
    delta_true = np.array([0.0, 0.0004, 0.0005])
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng) - delta_true
    fit = fit_line(p0, p1, PRM)
    assert axis_angle_deg(fit.axis, AXIS) < 0.5
    assert R - 0.0004 < fit.radius_m <= R + 1e-5
    side, _ = _frame(AXIS)
    assert (fit.point - POINT) @ side == pytest.approx(0.0, abs=5e-5)


def test_delta_p_stays_inside_its_bounds():
    rng = np.random.default_rng(3)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng) + np.array([0, 0.0, 0.004])
    fit = fit_line(p0, p1, PRM)  # needs delta_z = -4 mm, but delta_z is bounded to [0, 2] mm
    assert 0.0 <= fit.delta_p_m[2] <= PRM.delta_p_bounds_m[2] + 1e-9
    assert np.all(np.abs(fit.delta_p_m[:2]) <= np.array(PRM.delta_p_bounds_m[:2]) + 1e-9)


def test_warm_start_and_preconditioning_reach_the_same_optimum_faster():
    rng = np.random.default_rng(4)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng)
    plain = fit_line(p0, p1, PRM, precondition=False, ftol=1e-12)
    pre = fit_line(p0, p1, PRM, ftol=1e-12)
    assert axis_angle_deg(plain.axis, pre.axis) < 0.01
    assert plain.radius_m == pytest.approx(pre.radius_m, abs=2e-6)
    q0 = cylinder_points(AXIS, POINT + [0, 1e-4, 0], R, -0.006, 0.006, False, rng)
    q1 = cylinder_points(AXIS, POINT + [0, 1e-4, 0], R, -0.006, 0.006, True, rng)
    cold = fit_line(q0, q1, PRM)
    warm = fit_line(q0, q1, PRM, theta0_mm=pre.theta_mm)
    assert warm.n_iter < cold.n_iter
    assert axis_angle_deg(warm.axis, cold.axis) < 0.05


def test_pca_baseline_fails_where_eq3_does_not():
    """Fig. 5(c): contact patches offset along the cable on the two sensors."""
    rng = np.random.default_rng(5)
    p0 = cylinder_points(AXIS, POINT, R, -0.007, -0.001, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, 0.001, 0.007, True, rng)
    fit = fit_line(p0, p1, PRM)
    pca_axis, _, _ = pca_line(np.vstack([p0, p1]))
    assert axis_angle_deg(fit.axis, AXIS) < 1.0
    assert axis_angle_deg(pca_axis, AXIS) > 15.0


def test_single_sensor_points_still_fit():
    rng = np.random.default_rng(6)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng, half_angle_deg=35)
    fit = fit_line(p0, np.zeros((0, 3)), PRM)
    assert axis_angle_deg(fit.axis, AXIS) < 1.0


def test_gauss_newton_model_is_the_jacobian_product_and_the_exact_gradient():
    from routing.tactile import linefit as lf

    rng = np.random.default_rng(10)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng, n=80) * 1e3
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng, n=60) * 1e3
    theta = np.array([0.97, 0.2, 0.05, 0.1, 0.7, 2.0, 2.1, 0.1, -0.2, 0.3])
    q_pts = lf._homogeneous_mm(p0, p1, 1.0)
    reg10 = lf._reg10(PRM)

    def residuals(th):
        return lf._residuals(th, q_pts)[2]

    jac = np.empty((q_pts.shape[1], 10))
    for i in range(10):
        h = np.zeros(10)
        h[i] = 1e-6
        jac[:, i] = (residuals(theta + h) - residuals(theta - h)) / 2e-6
    j9 = jac[:, lf._FREE]
    h_add = np.diag(reg10[lf._FREE] + 1e-8)
    h, g, f = lf._gauss_newton_model(theta, q_pts, reg10[lf._FREE], h_add)
    c = np.zeros(9)
    c[0:3] = 2.0 * theta[0:3]
    expected_h = j9.T @ j9 / j9.shape[0] + h_add + np.outer(c, c)
    assert np.allclose(h, expected_h, rtol=1e-6, atol=1e-9)
    cost, grad = line_fit_cost(theta, p0, p1, PRM)
    assert f == pytest.approx(cost, rel=1e-12)
    assert np.allclose(g, grad[lf._FREE], rtol=1e-10, atol=1e-13)


def test_warm_fit_reaches_the_tight_optimum():
    """The Gauss-Newton predictor and SLSQP at ftol 1e-6 land within a hair of a 1e-13 solve."""
    rng = np.random.default_rng(11)
    p0 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, False, rng)
    p1 = cylinder_points(AXIS, POINT, R, -0.006, 0.006, True, rng)
    tight = fit_line(p0, p1, PRM, ftol=1e-13, max_iter=500)
    start = tight.theta_mm + np.array([0.0, 0.03, 0.0, 0.0, 0.2, 0.1, -0.1, 0.05, 0.1, 0.1])
    warm = fit_line(p0, p1, PRM, theta0_mm=start)
    cold = fit_line(p0, p1, PRM)
    assert warm.success and warm.n_iter < cold.n_iter
    assert warm.cost - tight.cost < 1e-6
    assert axis_angle_deg(warm.axis, tight.axis) < 0.1
    assert abs(warm.radius_m - tight.radius_m) < 2e-5


def test_elongation_closed_form_matches_numpy_eigenvalues():
    rng = np.random.default_rng(12)
    for _ in range(200):
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        pts = rng.normal(size=(40, 3)) * rng.uniform(1e-4, 3e-3, 3) @ rot
        c = pts - pts.mean(axis=0)
        ev = np.linalg.eigvalsh(c.T @ c)
        assert elongation(pts) == pytest.approx(ev[2] / ev[1], rel=1e-8)
    assert elongation(np.zeros((2, 3))) == 0.0
    assert elongation(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]])) > 1e6
