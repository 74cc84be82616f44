"""The per-frame estimator on synthetic cylinder imprints, and its handling of bad input."""

from __future__ import annotations

import numpy as np
import pytest

from routing.errors import ConfigError, TactileError
from routing.tactile import TactileEstimator, TactileParams
from routing.tactile.evaluate import axis_angle_deg
from routing.tactile.synthetic import parallel_pose_1_in_0, render_pair

GAP = 0.0042
POSE = parallel_pose_1_in_0(GAP)


def _axis(yaw_deg: float, tilt_deg: float = 0.0) -> np.ndarray:
    a = np.array([np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg)), np.sin(np.radians(tilt_deg))])
    return a / np.linalg.norm(a)


@pytest.mark.parametrize("yaw, tilt", [(0, 0), (25, 0), (-30, 4), (10, -6)])
def test_synthetic_cable_pose_is_recovered(yaw, tilt):
    axis = _axis(yaw, tilt)
    point = np.array([0.0, 0.0007, GAP / 2])
    d0, d1 = render_pair(axis, point, 0.0024, POSE, rng=np.random.default_rng(yaw + 100))
    e = TactileEstimator().estimate(d0, d1, POSE)
    assert e.good_contact, e.reason
    assert e.reason is None
    assert axis_angle_deg(e.axis, axis) < 0.5
    t = -point[0] / axis[0]
    truth = point + t * axis
    assert e.pose[1] == pytest.approx(truth[1], abs=1e-4)
    assert e.pose[2] == pytest.approx(truth[2], abs=1e-4)
    assert e.pose[5] == pytest.approx(np.radians(yaw), abs=np.radians(0.5))
    assert e.pose[4] == pytest.approx(-np.radians(tilt), abs=np.radians(0.5))
    assert 0.0018 < e.radius_m < 0.0030
    assert e.n_points[0] > 100 and e.n_points[1] > 100
    assert e.time_ms > 0


def test_normal_proxy_grows_with_indentation():
    axis = _axis(5)
    out = []
    for radius in (0.00225, 0.00235, 0.0025):  # deeper imprint for a fatter cable in the same gap
        d0, d1 = render_pair(axis, [0, 0, GAP / 2], radius, POSE, rng=np.random.default_rng(1))
        e = TactileEstimator().estimate(d0, d1, POSE)
        assert e.good_contact
        out.append(e.normal_proxy_mm[0])
    assert out[0] < out[1] < out[2]
    # mean depth above the plane of a circular imprint of depth h is about 2/3 h (parabolic cap)
    assert out[2] == pytest.approx(2 / 3 * (2 * 0.0025 - GAP) / 2 * 1e3, rel=0.35)


def test_shear_is_the_mean_marker_displacement_inside_the_contact():
    d0, d1 = render_pair(_axis(0), [0, 0, GAP / 2], 0.0024, POSE, rng=np.random.default_rng(2))
    cols, rows = np.meshgrid(np.arange(10, 320, 25.0), np.arange(10, 240, 25.0))
    init = np.stack([cols.ravel(), rows.ravel()], axis=1)
    now = init.copy()
    inside = np.abs(init[:, 0] - 160) < 30   # markers on the cable strip (columns ~ y = 0)
    now[inside] += [4.0, -2.0]               # +4 px in columns (+y), -2 px in rows (+x)
    e = TactileEstimator().estimate(d0, d1, POSE, markers0=(now, init), markers1=(init, init))
    sx, sy = e.shear_mm[0]
    assert sx == pytest.approx(2.0 * 14.3 / 240, rel=0.05)
    assert sy == pytest.approx(4.0 * 18.6 / 320, rel=0.05)
    assert np.allclose(e.shear_mm[1], 0.0)
    assert TactileEstimator().estimate(d0, d1, POSE).shear_mm == (None, None)


def test_warm_start_is_used_and_reset_forgets_it():
    est = TactileEstimator()
    d0, d1 = render_pair(_axis(10), [0, 0, GAP / 2], 0.0024, POSE)
    first = est.estimate(d0, d1, POSE)
    second = est.estimate(d0, d1, POSE)
    assert second.fit.n_iter <= first.fit.n_iter
    assert axis_angle_deg(first.axis, second.axis) < 0.05
    est.reset()
    again = est.estimate(d0, d1, POSE)
    assert again.fit.n_iter == first.fit.n_iter


def _good_pair():
    return render_pair(_axis(0), [0, 0, GAP / 2], 0.0024, POSE)


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d[:100], "shape (100, 320), expected (240, 320)"),
    (lambda d: d.astype(np.uint16), "dtype uint16"),
    (lambda d: d.astype(np.int32), "dtype int32"),
    (lambda d: np.where(np.arange(320) == 7, np.nan, d).astype(np.float32), "240 NaN/inf pixels"),
    (lambda d: np.where(np.arange(320) == 7, np.inf, d).astype(np.float32), "NaN/inf"),
    (lambda d: d.tolist(), "expected a numpy array"),
    (lambda d: d.astype(complex), "dtype complex128"),
])
def test_bad_images_give_good_contact_false_with_a_reason(mutate, words):
    d0, d1 = _good_pair()
    e = TactileEstimator().estimate(d0, mutate(d1), POSE)
    assert not e.good_contact
    assert "sensor 1 depth" in e.reason and words in e.reason
    assert e.axis is None and e.pose is None and e.radius_m is None
    row = e.to_json(frame=3)
    assert row["good_contact"] is False and row["reason"] == e.reason and row["frame"] == 3


def test_float64_images_are_accepted():
    d0, d1 = _good_pair()
    assert TactileEstimator().estimate(d0.astype(np.float64), d1, POSE).good_contact


def test_blank_frames_report_too_little_contact():
    rng = np.random.default_rng(5)
    blank = (0.4 + 0.2 * rng.standard_normal((240, 320))).astype(np.float32)
    e = TactileEstimator().estimate(blank, blank.copy(), POSE)
    assert not e.good_contact and "too little contact" in e.reason
    flat = np.zeros((240, 320), np.float32)
    e = TactileEstimator().estimate(flat, flat, POSE)
    assert not e.good_contact
    assert "constant image (blank or saturated)" in e.reason


def test_saturated_frames_are_rejected():
    sat = np.full((240, 320), 55.5, np.float32)     # uint16 65535 decoded
    e = TactileEstimator().estimate(sat, sat, POSE)
    assert not e.good_contact and "constant image" in e.reason
    half = np.zeros((240, 320), np.float32)
    half[:, :200] = 55.5                            # most of the gel pressed flat
    half += np.random.default_rng(0).normal(0, 0.1, half.shape).astype(np.float32)
    d0, _ = _good_pair()
    e = TactileEstimator().estimate(d0, half, POSE)
    assert not e.good_contact and "sensor 1: most of the gel is indented" in e.reason


def test_round_blob_is_not_a_cable():
    rng = np.random.default_rng(6)
    img = (0.4 + 0.2 * rng.standard_normal((240, 320))).astype(np.float32)
    rr, cc = np.mgrid[0:240, 0:320]
    img[(rr - 120) ** 2 + (cc - 160) ** 2 < 40**2] += 3.0
    e = TactileEstimator().estimate(img, img.copy(), POSE)
    assert not e.good_contact and "not elongated" in e.reason


def test_bad_pose_and_markers_raise_named_errors():
    d0, d1 = _good_pair()
    est = TactileEstimator()
    with pytest.raises(TactileError, match="pose_1_in_0"):
        est.estimate(d0, d1, np.eye(3))
    with pytest.raises(TactileError, match="markers0"):
        est.estimate(d0, d1, POSE, markers0=np.zeros((5, 2)))
    with pytest.raises(TactileError, match=r"markers1\[0\]"):
        est.estimate(d0, d1, POSE, markers1=(np.zeros(5), np.zeros(5)))
    with pytest.raises(TactileError, match="at rest"):
        est.estimate(d0, d1, POSE, markers0=(np.zeros((4, 2)), np.zeros((5, 2))))


@pytest.mark.parametrize("field, value, words", [
    ("image_shape", (0, 320), "image_shape"),
    ("sigma_factor", -1.0, "sigma_factor"),
    ("gmm_stride_px", 2.5, "gmm_stride_px"),
    ("gap_z_range_m", (0.006, 0.004), "gap_z_range_m"),
    ("delta_p_bounds_m", (0.002, -0.001, 0.0), "delta_p_bounds_m"),
    ("w_radius", float("nan"), "w_radius"),
    ("bottom_band_m", 0.02, "bottom_band_m"),
    ("image_shape", (240, 320, 3), "a tuple of 2 numbers"),
    ("gel_size_m", 0.0143, "a tuple of 2 numbers"),
    ("point_stride_px", "4", "finite numbers"),
])
def test_bad_parameters_are_named(field, value, words):
    with pytest.raises(ConfigError, match=words):
        TactileParams(**{field: value})


def test_numpy_scalars_are_valid_parameters():
    assert TactileParams(sigma_factor=np.float32(2.5), point_stride_px=np.int64(4)).sigma_factor == 2.5


def test_a_line_fit_that_does_not_converge_is_not_reported_as_good(monkeypatch):
    import routing.tactile.estimator as est_mod

    real = est_mod.fit_line
    calls = []

    def capped(*args, **kwargs):
        calls.append(kwargs.get("theta0_mm") is not None)
        return real(*args, **{**kwargs, "max_iter": 1})

    d0, d1 = _good_pair()
    est = TactileEstimator()
    est._theta_mm = np.array([0.9, 0.4, 0.1, 0.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0])  # a poor warm start
    monkeypatch.setattr(est_mod, "fit_line", capped)
    e = est.estimate(d0, d1, POSE)
    assert calls == [True, False]          # warm, then one cold retry
    assert not e.good_contact and "line fit did not converge" in e.reason
    assert est._theta_mm is None
    monkeypatch.setattr(est_mod, "fit_line", real)
    assert est.estimate(d0, d1, POSE).good_contact


def test_estimate_frames_takes_backend_tactile_frames():
    from routing.backend import TactileFrame

    d0, d1 = _good_pair()
    init = np.array([[160.0, 120.0], [10.0, 10.0]])
    f0 = TactileFrame(sensor=0, depth=d0, stamp_s=0.0, marker_px=init + [2.0, 0.0], marker_init_px=init)
    f1 = TactileFrame(sensor=1, depth=d1, stamp_s=0.0)
    e = TactileEstimator().estimate_frames(f0, f1, POSE)
    assert e.good_contact
    assert e.shear_mm[0][1] == pytest.approx(2.0 * 18.6 / 320)   # only the marker on the cable
    assert e.shear_mm[1] is None
    with pytest.raises(TactileError, match="sensor 1; pass sensor 0 then sensor 1"):
        TactileEstimator().estimate_frames(f1, f0, POSE)


def test_shear_with_the_segmentation_box_equals_shear_on_the_whole_mask():
    from routing.tactile.estimator import marker_shear_mm

    prm = TactileParams()
    rng = np.random.default_rng(9)
    for trial in range(20):
        mask = np.zeros(prm.image_shape, np.uint8)
        y0, x0 = int(rng.integers(0, 200)), int(rng.integers(0, 280))
        y1, x1 = y0 + int(rng.integers(1, 40)), x0 + int(rng.integers(1, 40))
        mask[y0:y1, x0:x1] = 255
        now = rng.uniform([-3, -3], [323, 243], (80, 2))   # (column, row), some outside the image
        init = now - rng.normal(0.0, 2.0, now.shape)
        init[:3] = np.nan                                 # lost markers
        full = marker_shear_mm(now, init, mask, prm)
        boxed = marker_shear_mm(now, init, mask, prm, box=(y0, y1, x0, x1))
        assert np.allclose(full, boxed, rtol=1e-12, atol=1e-15), trial
