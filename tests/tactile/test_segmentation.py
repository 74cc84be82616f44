"""Contact segmentation: the 1-D EM, the threshold rule and the mask cleaning."""

from __future__ import annotations

import numpy as np
import pytest

from routing.tactile.params import TactileParams
from routing.tactile.segmentation import clean_mask, fit_gmm_1d, segment_contact


def test_em_recovers_a_known_mixture():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0.4, 0.3, 8000), rng.normal(3.0, 1.0, 2000)])
    g = fit_gmm_1d(x, tol=1e-7, max_iter=500)
    k = g.background
    assert g.weights[k] == pytest.approx(0.8, abs=0.02)
    assert g.means[k] == pytest.approx(0.4, abs=0.03)
    assert g.sigmas[k] == pytest.approx(0.3, abs=0.03)
    assert g.means[1 - k] == pytest.approx(3.0, abs=0.1)
    assert g.sigmas[1 - k] == pytest.approx(1.0, abs=0.1)


def test_em_is_deterministic_and_warm_start_converges_to_the_same_fit():
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(0.0, 0.2, 700), rng.normal(2.0, 0.5, 100)])
    a = fit_gmm_1d(x, tol=1e-8, max_iter=1000)
    b = fit_gmm_1d(x, tol=1e-8, max_iter=1000)
    assert np.array_equal(a.means, b.means)
    w = fit_gmm_1d(x, init=a, tol=1e-8, max_iter=1000)
    assert np.allclose(np.sort(w.means), np.sort(a.means), atol=1e-3)
    assert w.n_iter < a.n_iter


def test_constant_values_give_a_degenerate_fit_without_crashing():
    g = fit_gmm_1d(np.full(500, 7.0))
    assert g.n_iter == 0
    assert g.means[g.background] == 7.0


def _strip_image(params: TactileParams, depth: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    img = 0.4 + 0.2 * rng.standard_normal(params.image_shape)
    truth = np.zeros(params.image_shape, bool)
    truth[:, 140:180] = True  # a 40-px (2.3 mm) wide strip along x
    img[truth] += depth
    return img.astype(np.float32), truth


def test_threshold_is_mu_plus_three_sigma_and_strip_is_found():
    prm = TactileParams()
    img, truth = _strip_image(prm)
    seg = segment_contact(img, prm)
    # background N(0.4, 0.2): 3 sigma = 0.6 < min margin 1.0 -> threshold = mu + 1.0
    assert seg.plane_depth == pytest.approx(0.4, abs=0.03)
    assert seg.threshold == pytest.approx(1.4, abs=0.05)
    m = seg.mask > 0
    iou = np.count_nonzero(m & truth) / np.count_nonzero(m | truth)
    assert iou > 0.97


def test_margin_wins_over_sigma_only_when_larger():
    rng = np.random.default_rng(4)
    img = (0.0 + 0.6 * rng.standard_normal((240, 320))).astype(np.float32)
    img[:, 100:140] += 6.0
    seg = segment_contact(img, TactileParams(min_margin_depth=1.0))
    assert seg.threshold == pytest.approx(1.8, abs=0.1)  # 3 * 0.6 > 1.0


def test_small_regions_are_removed_and_holes_closed():
    prm = TactileParams()
    raw = np.zeros(prm.image_shape, np.uint8)
    raw[50:60, 50:60] = 255            # 100 px < min area (~289 px): removed
    raw[:, 200:240] = 255              # the cable strip
    raw[100:104, 210:214] = 0          # a marker-sized hole: closed
    out = clean_mask(raw, prm)
    assert prm.min_region_area_px == pytest.approx(289, abs=2)
    assert not out[50:60, 50:60].any()
    assert out[100:104, 210:214].all()
    assert out[:, 205:235].all()


def test_bottom_band_is_cleared_when_configured():
    prm = TactileParams(bottom_band_m=0.003)  # 3 mm of 14.3 mm -> 50 rows
    img, _ = _strip_image(prm)
    seg = segment_contact(img, prm)
    band = prm.bottom_band_px
    assert band == 50
    assert not seg.mask[-band:].any()
    assert seg.mask[: -band - 5, 150:170].all()


def test_cropped_cleaning_equals_whole_image_cleaning_on_random_masks():
    from routing.tactile.segmentation import _clean_mask_full

    prm = TactileParams()
    rng = np.random.default_rng(7)
    for trial in range(20):
        raw = np.zeros(prm.image_shape, np.uint8)
        for _ in range(rng.integers(1, 8)):
            r, c = rng.integers(0, 240), rng.integers(0, 320)
            h, w = rng.integers(1, 60), rng.integers(1, 60)
            raw[r:r + h, c:c + w] = 255
        raw[rng.random(prm.image_shape) < 0.002] = 255  # speckle
        if trial % 5 == 0:
            raw[:, :3] = 255                            # touching the image border
        assert np.array_equal(clean_mask(raw, prm), _clean_mask_full(raw, prm)), trial
    assert not clean_mask(np.zeros(prm.image_shape, np.uint8), prm).any()


def test_cleaning_with_more_than_255_regions_uses_the_slow_path_correctly():
    from routing.tactile.segmentation import _clean_mask_full

    prm = TactileParams()
    raw = np.zeros(prm.image_shape, np.uint8)
    raw[::6, ::6] = 255           # 1600 isolated pixels: > 255 labels
    raw[:, 100:130] = 255         # one real strip
    out = clean_mask(raw, prm)
    assert np.array_equal(out, _clean_mask_full(raw, prm))
    assert out[:, 105:125].all() and not out[:, 200:].any()



def test_segmentation_box_holds_every_mask_pixel_and_is_16_aligned():
    from routing.tactile.segmentation import _clean_mask_box

    prm = TactileParams()
    rng = np.random.default_rng(8)
    for trial in range(20):
        raw = np.zeros(prm.image_shape, np.uint8)
        r, c = rng.integers(0, 200), rng.integers(0, 300)
        raw[r:r + rng.integers(20, 80), c:c + rng.integers(20, 80)] = 255
        mask, box = _clean_mask_box(raw, prm)
        y0, y1, x0, x1 = box
        outside = mask.copy()
        outside[y0:y1, x0:x1] = 0
        assert mask.any() and not outside.any(), trial
        assert (x1 - x0) % 16 == 0 and 0 <= x0 < x1 <= prm.image_shape[1]
    assert _clean_mask_box(np.zeros(prm.image_shape, np.uint8), prm)[1] is None


def test_cleaning_leaves_its_input_alone_even_for_a_whole_image_box():
    prm = TactileParams()
    raw = np.zeros(prm.image_shape, np.uint8)
    raw[0, :] = raw[-1, :] = raw[:, 0] = raw[:, -1] = 255   # the box is the whole image
    raw[100, 100] = 255                                     # a speck to remove
    before = raw.copy()
    out = clean_mask(raw, prm)
    assert np.array_equal(raw, before)
    assert out[100, 100] == 0 and out[0, 50] == 255
