"""Tests for workers.geometry.siftflow: dense SIFT and SIFT flow (Liu et al., TPAMI 2011).

Inputs are smoothed random noise (textured everywhere), with flows known by construction.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from workers.geometry.siftflow import (
    SiftFlowResult,
    dense_sift,
    flow_energy,
    sift_flow,
    siftflow_distance,
)


def texture(h: int, w: int, seed: int = 0, sigma: float = 2.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    a = gaussian_filter(rng.standard_normal((h, w)), sigma)
    a = (a - a.min()) / (a.max() - a.min())
    return np.round(20 + 200 * a).astype(np.uint8)


def shifted_pair(n: int, u: int, v: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """image1 (y, x) == image2 (y + v, x + u): the true flow is (u, v) everywhere."""
    m = 16
    big = texture(n + 2 * m, n + 2 * m, seed)
    im1 = big[m : m + n, m : m + n]
    im2 = big[m - v : m - v + n, m - u : m - u + n]
    return im1, im2


def epe(r: SiftFlowResult, u: np.ndarray, v: np.ndarray, mask: np.ndarray) -> float:
    return float(np.mean(np.hypot(r.u - u, r.v - v)[mask]))


def interior(shape: tuple[int, int], margin: int = 10) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    m[margin:-margin, margin:-margin] = True
    return m


# --------------------------------------------------------------------------- dense SIFT


def test_dense_sift_shape_dtype_and_normalisation() -> None:
    im = texture(40, 56)
    s = dense_sift(im)
    assert s.shape == (40, 56, 128)
    assert s.dtype == np.uint8
    norms = np.linalg.norm(s.astype(np.float64) / 255, axis=2)
    assert np.allclose(norms, 1.0, atol=0.03)
    # clipped at 0.2 then renormalised: no component far above 0.2 / (norm after clip)
    assert s.max() < 255


def test_dense_sift_invariant_to_brightness_offset_and_deterministic() -> None:
    im = texture(48, 48)
    a = dense_sift(im)
    b = dense_sift(im + np.uint8(30))
    assert np.array_equal(a, b)
    assert np.array_equal(a, dense_sift(im.copy()))
    assert np.array_equal(a, dense_sift(im.astype(np.float64)))


def test_dense_sift_flat_is_zero_and_translation_equivariant() -> None:
    assert not dense_sift(np.full((20, 20), 90, np.uint8)).any()
    big = texture(60, 60)
    a = dense_sift(big[0:50, 0:50])
    b = dense_sift(big[3:53, 5:55])
    # away from the borders (descriptor reach 2 cells = 6 px, + gradient/kernel)
    assert np.array_equal(a[3 + 10 : 40, 5 + 10 : 40], b[10 : 40 - 3, 10 : 40 - 5])


# --------------------------------------------------------------------------- SIFT flow


def test_identical_images_give_zero_flow() -> None:
    im = texture(64, 64, seed=3)
    r = sift_flow(im, im)
    assert not r.u.any() and not r.v.any()
    assert r.displacement == 0.0
    assert r.data_energy == 0.0
    assert siftflow_distance(im, im) == 0.0


def test_translation_recovered() -> None:
    im1, im2 = shifted_pair(96, 3, -2, seed=1)
    r = sift_flow(im1, im2)
    mask = interior(im1.shape)
    assert epe(r, np.full(im1.shape, 3), np.full(im1.shape, -2), mask) <= 0.5
    assert r.u.dtype == np.int64 and r.u.shape == im1.shape


def test_piecewise_constant_flow_recovered() -> None:
    n, m = 112, 16
    big = texture(n + 2 * m, n + 2 * m, seed=5)
    im2 = big[m : m + n, m : m + n]
    flows = ((2, 1), (-3, -2))  # (u, v) of the left / right half of image 1
    im1 = np.empty((n, n), np.uint8)
    tu = np.empty((n, n), int)
    tv = np.empty((n, n), int)
    half = n // 2
    for k, (u, v) in enumerate(flows):
        cols = slice(0, half) if k == 0 else slice(half, n)
        src = big[m + v : m + v + n, m + u : m + u + n]  # src(y, x) = im2(y + v, x + u)
        im1[:, cols] = src[:, cols]
        tu[:, cols] = u
        tv[:, cols] = v
    r = sift_flow(im1, im2)
    mask = interior((n, n))
    mask[:, half - 8 : half + 8] = False  # the boundary band
    assert epe(r, tu, tv, mask) <= 0.5


def test_energy_not_higher_than_zero_flow_and_consistent() -> None:
    im1, im2 = shifted_pair(80, -2, 3, seed=7)
    r = sift_flow(im1, im2)
    s1, s2 = dense_sift(im1), dense_sift(im2)
    e = flow_energy(s1, s2, r.u, r.v, outside_cost=r.outside_cost)
    assert e == pytest.approx(r.energy, rel=1e-6)
    zero = np.zeros_like(r.u)
    assert r.energy <= flow_energy(s1, s2, zero, zero, outside_cost=r.outside_cost)
    assert r.data_energy <= r.energy


def test_flow_energy_terms() -> None:
    s1 = dense_sift(texture(24, 24, seed=2))
    zero = np.zeros((24, 24), int)
    assert flow_energy(s1, s1, zero, zero) == 0.0
    u = np.ones((24, 24), int)  # constant flow: no smoothness, range = eta * 1 per pixel
    e = flow_energy(s1, s1, u, zero, eta=0.005, outside_cost=0.0, alpha=2.0)
    data = flow_energy(s1, s1, u, zero, eta=0.0, outside_cost=0.0)
    assert e - data == pytest.approx(0.005 * 24 * 24)
    step = zero.copy()
    step[:, 12:] = 30  # 24 vertical edges with |du| = 30: alpha * 30 = 60 > d = 40
    e_step = flow_energy(s1, s1, step, zero, alpha=2.0, d=40.0, eta=0.0, outside_cost=0.0)
    e_data = flow_energy(s1, s1, step, zero, alpha=0.0, d=40.0, eta=0.0, outside_cost=0.0)
    assert e_step - e_data == pytest.approx(24 * 40.0)


def test_different_sizes() -> None:
    big = texture(140, 130, seed=9)
    im2 = big[10:130, 5:125]  # 120 x 120
    im1 = big[30:110, 22:102]  # 80 x 80, im1(y, x) = im2(y + 20, x + 17)
    r = sift_flow(im1, im2, top_window=4)  # 20 / 8 = 2.5, 17 / 8 = 2.1 coarse px at top
    assert r.u.shape == (80, 80)
    mask = interior(im1.shape)
    assert epe(r, np.full(im1.shape, 17), np.full(im1.shape, 20), mask) <= 0.5
    # and the other way round (image 1 larger: its border maps outside image 2)
    r2 = sift_flow(im2, im1, top_window=4)
    assert r2.u.shape == (120, 120)
    inner = np.zeros((120, 120), bool)
    inner[30:70, 27:77] = True
    assert epe(r2, np.full((120, 120), -17), np.full((120, 120), -20), inner) <= 0.5
    assert np.isfinite(r2.energy)


def test_distance_orders_same_texture_first() -> None:
    im1, im2 = shifted_pair(64, 1, 1, seed=11)
    other = texture(64, 64, seed=12)
    for score in ("displacement", "energy", "data"):
        near = siftflow_distance(im1, im2, score=score)
        far = siftflow_distance(im1, other, score=score)
        assert near < far, score


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "image",
    [np.zeros((8, 8, 3), np.uint8), np.zeros(10, np.uint8), np.zeros((3, 20), np.uint8)],
)
def test_bad_images(image: np.ndarray) -> None:
    with pytest.raises(ValueError):
        dense_sift(image)
    with pytest.raises(ValueError):
        sift_flow(image, texture(20, 20))


def test_bad_values() -> None:
    im = texture(20, 20).astype(float)
    im[3, 3] = np.nan
    with pytest.raises(ValueError):
        dense_sift(im)
    with pytest.raises(ValueError):
        dense_sift(np.zeros((10, 10), bool))


@pytest.mark.parametrize(
    "kw",
    [
        {"alpha": -1.0},
        {"d": 0.0},
        {"eta": float("nan")},
        {"levels": 0},
        {"top_window": -1},
        {"window": -2},
        {"iterations": 0},
        {"data_truncation": 0.0},
        {"window_growth": -1},
    ],
)
def test_bad_params(kw: dict[str, float]) -> None:
    im = texture(20, 20)
    with pytest.raises(ValueError):
        sift_flow(im, im, **kw)  # type: ignore[arg-type]


def test_bad_types_and_score() -> None:
    im = texture(20, 20)
    with pytest.raises(TypeError):
        dense_sift(im, cell_size=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        dense_sift(im, cell_size=0)
    with pytest.raises(TypeError):
        sift_flow(im, im, levels=2.0)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        sift_flow(im, im, multigrid="yes")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        siftflow_distance(im, im, score="nope")


def test_small_images_reduce_levels() -> None:
    im1, im2 = shifted_pair(12, 1, 0, seed=4)
    r = sift_flow(im1, im2, levels=4)
    assert r.u.shape == (12, 12)


# --------------------------------------------------------------------------- multigrid


def test_coarser_grid_sums_blocks_and_averages_offsets() -> None:
    from workers.geometry.siftflow.flow import _coarser_grid

    rng = np.random.default_rng(3)
    dat = rng.integers(0, 50, (5, 3, 3, 3)).astype(np.float32)
    off = rng.integers(-4, 5, (2, 5, 3)).astype(np.int32)
    dat_c, off_c = _coarser_grid(dat, off)
    assert dat_c.shape == (3, 2, 3, 3) and off_c.shape == (2, 3, 2)
    for yc in range(3):
        for xc in range(2):
            block = (slice(2 * yc, 2 * yc + 2), slice(2 * xc, 2 * xc + 2))
            assert np.array_equal(dat_c[yc, xc], dat[block].sum(axis=(0, 1)))
            for p in range(2):
                # C integer division: the mean truncated towards zero
                assert off_c[p, yc, xc] == int(np.trunc(off[p][block].mean()))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_multigrid_lowers_the_energy_of_a_hard_match(seed: int) -> None:
    # two unrelated textures: no true flow, so the labelling is a real optimisation problem
    a, b = texture(64, 96, seed), texture(64, 96, seed + 100)
    plain = sift_flow(a, b, multigrid=False, window_growth=0)
    fine = sift_flow(a, b)
    assert fine.energy < plain.energy
    s1, s2 = dense_sift(a), dense_sift(b)
    assert flow_energy(s1, s2, fine.u, fine.v, outside_cost=fine.outside_cost) == pytest.approx(
        fine.energy, rel=1e-6
    )
