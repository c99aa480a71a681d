"""Tests for workers.geometry.descriptors: D2 shape distribution and saliency histogram."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from synthetic import MouldingSpec, generate_moulding
from tests.support import meshes
from workers.geometry.descriptors import (
    d2_descriptor,
    d2_distance,
    saliency_histogram,
    saliency_histogram_distance,
)

PAIRS = 1 << 18  # a quarter of the default: sampling noise ~0.012 L1, four times faster


@pytest.fixture(scope="module")
def sphere() -> tuple[np.ndarray, np.ndarray]:
    mesh = trimesh.creation.icosphere(subdivisions=3)
    return np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)


@pytest.fixture(scope="module")
def long_box() -> tuple[np.ndarray, np.ndarray]:
    return meshes.box_mesh(4, size=(10.0, 1.0, 1.0))


def curvature_proxy(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A synthetic saliency: curvature at a fixed physical scale, so nearly mesh independent.

    8000 points uniform on the surface (the same density whatever the triangulation); each
    vertex's offset from the centroid of its 64 nearest points, over the squared typical radius
    of those neighbourhoods (about half the mean curvature on a smooth surface), plus a floor of
    ``0.01 / radius`` so flat areas are not pure rounding noise.
    """
    a = vertices[faces[:, 0]]
    ab, ac = vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a
    area = 0.5 * np.linalg.norm(np.cross(ab, ac), axis=1)
    rng = np.random.default_rng(0)
    face = rng.choice(len(faces), 8000, p=area / area.sum())
    r1, r2 = np.sqrt(rng.random(8000)), rng.random(8000)
    points = a[face] + (r1 * (1 - r2))[:, None] * ab[face] + (r1 * r2)[:, None] * ac[face]
    distance, index = cKDTree(points).query(vertices, k=64)
    radius = float(np.median(distance[:, -1]))
    offset = np.linalg.norm(vertices - points[index].mean(axis=1), axis=1)
    return offset / radius**2 + 0.01 / radius


@pytest.fixture(scope="module")
def mouldings() -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Egg-and-dart at two resolutions and a plain moulding, with the curvature proxy."""
    out = {}
    for name, pattern, vertices in [
        ("egg-coarse", "egg-and-dart", 8_000),
        ("egg-fine", "egg-and-dart", 32_000),
        ("plain", "plain", 32_000),
        ("rope", "rope", 32_000),
    ]:
        generated = generate_moulding(MouldingSpec(pattern=pattern, target_vertices=vertices))
        v, f = generated.vertices, generated.faces
        out[name] = (v, f, curvature_proxy(v, f))
    return out


# --------------------------------------------------------------------------- D2


def test_d2_is_a_probability_vector_and_deterministic(sphere):
    first = d2_descriptor(*sphere, pairs=PAIRS)
    assert first.shape == (64,) and first.dtype == np.float64
    assert first.min() >= 0 and first.sum() == pytest.approx(1.0)
    np.testing.assert_array_equal(first, d2_descriptor(*sphere, pairs=PAIRS))
    assert not np.array_equal(first, d2_descriptor(*sphere, pairs=PAIRS, seed=1))
    assert d2_descriptor(*sphere, pairs=1000, bins=16).shape == (16,)


def test_d2_is_invariant_to_rigid_motion_and_uniform_scale(sphere, long_box):
    for vertices, faces in (sphere, long_box):
        base = d2_descriptor(vertices, faces, pairs=PAIRS)
        rotation = Rotation.random(random_state=7).as_matrix()
        moved = vertices @ rotation.T + np.array([30.0, -4.0, 1e3])
        # Same seed: the same triangles and barycentric coordinates, so only rounding differs.
        assert d2_distance(base, d2_descriptor(moved, faces, pairs=PAIRS)) < 1e-3
        for factor in (1e-3, 37.0):
            scaled = d2_descriptor(vertices * factor, faces, pairs=PAIRS)
            assert d2_distance(base, scaled) < 1e-3
            # And with another seed, within sampling noise.
            other = d2_descriptor(vertices * factor, faces, pairs=PAIRS, seed=5)
            assert d2_distance(base, other) < 0.04


def test_d2_tells_a_sphere_from_a_long_box(sphere, long_box):
    sphere_a = d2_descriptor(*sphere, pairs=PAIRS, seed=0)
    sphere_b = d2_descriptor(*sphere, pairs=PAIRS, seed=1)
    box_a = d2_descriptor(*long_box, pairs=PAIRS, seed=0)
    box_b = d2_descriptor(*long_box, pairs=PAIRS, seed=1)
    noise = max(d2_distance(sphere_a, sphere_b), d2_distance(box_a, box_b))
    between = d2_distance(sphere_a, box_a)
    assert noise < 0.04
    assert between > 0.5
    assert between > 15 * noise


def test_d2_sampling_is_uniform_on_the_surface():
    """A box made of two very differently triangulated halves: the triangulation is irrelevant."""
    coarse_v, coarse_f = meshes.box_mesh(1, size=(4.0, 1.0, 1.0))
    fine_v, fine_f = meshes.box_mesh(8, size=(4.0, 1.0, 1.0))
    a = d2_descriptor(coarse_v, coarse_f, pairs=PAIRS)
    b = d2_descriptor(fine_v, fine_f, pairs=PAIRS, seed=3)
    assert d2_distance(a, b) < 0.04


def test_d2_ignores_zero_area_faces_and_validates(sphere):
    vertices, faces = sphere
    degenerate = np.vstack([faces, [[0, 0, 1], [2, 2, 2]]])
    assert (
        d2_distance(
            d2_descriptor(vertices, faces, pairs=PAIRS),
            d2_descriptor(vertices, degenerate, pairs=PAIRS),
        )
        < 0.04
    )
    with pytest.raises(ValueError, match="zero surface area"):
        d2_descriptor(np.zeros((3, 3)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="pairs"):
        d2_descriptor(vertices, faces, pairs=1)
    with pytest.raises(ValueError, match="bins"):
        d2_descriptor(vertices, faces, bins=0)
    with pytest.raises(ValueError, match="max_ratio"):
        d2_descriptor(vertices, faces, max_ratio=0.0)
    with pytest.raises(ValueError, match="shape"):
        d2_descriptor(vertices[:, :2], faces)
    with pytest.raises(ValueError, match=r"\[0, "):
        d2_descriptor(vertices, faces + len(vertices))


# --------------------------------------------------------------------------- saliency histogram


def test_saliency_histogram_is_a_probability_vector(mouldings):
    vertices, faces, saliency = mouldings["egg-fine"]
    histogram = saliency_histogram(vertices, faces, saliency)
    assert histogram.shape == (32,) and histogram.dtype == np.float64
    assert histogram.min() >= 0 and histogram.sum() == pytest.approx(1.0)
    assert saliency_histogram(vertices, faces, saliency, bins=8).shape == (8,)
    # Values beyond max_ratio times the mean are kept, in the last bin.
    spiky = saliency.copy()
    spiky[::50] *= 100.0
    assert saliency_histogram(vertices, faces, spiky)[-1] > histogram[-1]
    assert saliency_histogram(vertices, faces, spiky).sum() == pytest.approx(1.0)


def test_saliency_histogram_ignores_a_constant_factor_on_the_saliency(mouldings):
    vertices, faces, saliency = mouldings["egg-fine"]
    base = saliency_histogram(vertices, faces, saliency)
    for factor in (1e-6, 0.37, 250.0, 1e9):
        changed = saliency_histogram(vertices, faces, factor * saliency)
        assert saliency_histogram_distance(base, changed) < 1e-9
    # Contrast is part of the descriptor (docs: why not the log over its own range).
    assert (
        saliency_histogram_distance(base, saliency_histogram(vertices, faces, saliency**2)) > 0.01
    )


def test_saliency_histogram_ignores_rigid_motion_and_scale_of_the_mesh(mouldings):
    vertices, faces, saliency = mouldings["egg-coarse"]
    base = saliency_histogram(vertices, faces, saliency)
    rotation = Rotation.random(random_state=2).as_matrix()
    moved = 0.01 * vertices @ rotation.T + 5.0
    assert saliency_histogram_distance(base, saliency_histogram(moved, faces, saliency)) < 1e-9


def _grid(x0: float, x1: float, cells_x: int, cells_y: int) -> tuple[np.ndarray, np.ndarray]:
    """A flat grid over [x0, x1] x [0, 1], two triangles per cell."""
    x, y = np.meshgrid(np.linspace(x0, x1, cells_x + 1), np.linspace(0, 1, cells_y + 1))
    vertices = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    corner = (np.arange(cells_y)[:, None] * (cells_x + 1) + np.arange(cells_x)).ravel()
    right, up = corner + 1, corner + cells_x + 1
    faces = np.vstack(
        [np.column_stack([corner, right, up + 1]), np.column_stack([corner, up + 1, up])]
    )
    return vertices, faces


def test_saliency_histogram_weights_vertices_by_area():
    """Half of a strip meshed 36 times finer than the other half: area, not vertices, counts."""
    uniform_v, uniform_f = _grid(0.0, 2.0, 64, 32)
    fine_v, fine_f = _grid(0.0, 1.0, 96, 96)
    coarse_v, coarse_f = _grid(1.0, 2.0, 16, 16)
    mixed_v = np.vstack([fine_v, coarse_v])
    mixed_f = np.vstack([fine_f, coarse_f + len(fine_v)])
    # s = 1 + x: mean 2 over the area, so s / mean < 1 exactly on the fine half.
    uniform = saliency_histogram(uniform_v, uniform_f, 1 + uniform_v[:, 0], bins=8, max_ratio=2.0)
    mixed = saliency_histogram(mixed_v, mixed_f, 1 + mixed_v[:, 0], bins=8, max_ratio=2.0)
    assert saliency_histogram_distance(uniform, mixed) < 0.02
    assert mixed[:4].sum() == pytest.approx(0.5, abs=0.05)  # counting vertices: 0.96


def test_saliency_histogram_is_roughly_resolution_invariant(mouldings):
    histograms = {name: saliency_histogram(v, f, s) for name, (v, f, s) in mouldings.items()}
    same = saliency_histogram_distance(histograms["egg-coarse"], histograms["egg-fine"])
    for other in ("plain", "rope"):
        different = saliency_histogram_distance(histograms["egg-fine"], histograms[other])
        assert same < 0.5 * different, (same, other, different)


def test_saliency_histogram_edge_cases_and_validation(mouldings):
    vertices, faces, saliency = mouldings["egg-coarse"]
    constant = saliency_histogram(vertices, faces, np.full(len(vertices), 2.0), bins=6)
    np.testing.assert_array_equal(constant, [0, 0, 1, 0, 0, 0])  # s / mean = 1 in [1, 1.5)
    # a flat plate's saliency is zero everywhere: nothing stands out, all area at the bottom
    flat = saliency_histogram(vertices, faces, np.zeros_like(saliency), bins=6)
    np.testing.assert_array_equal(flat, [1, 0, 0, 0, 0, 0])
    with_zeros = saliency.copy()
    with_zeros[:10] = 0.0
    assert np.isfinite(saliency_histogram(vertices, faces, with_zeros)).all()
    # An unreferenced vertex has no area and does not count, whatever its saliency.
    extra_vertices = np.vstack([vertices, [[1e3, 1e3, 1e3]]])
    extra_saliency = np.append(saliency, 1e9)
    np.testing.assert_allclose(
        saliency_histogram(extra_vertices, faces, extra_saliency),
        saliency_histogram(vertices, faces, saliency),
    )
    for bad, message in [
        (saliency[:-1], "one per vertex"),
        (-saliency, "non-negative"),
        (np.where(np.arange(len(saliency)) == 3, np.nan, saliency), "finite"),
    ]:
        with pytest.raises(ValueError, match=message):
            saliency_histogram(vertices, faces, bad)
    with pytest.raises(ValueError, match="bins"):
        saliency_histogram(vertices, faces, saliency, bins=0)
    with pytest.raises(ValueError, match="max_ratio"):
        saliency_histogram(vertices, faces, saliency, max_ratio=-1.0)
    with pytest.raises(ValueError, match="zero surface area"):
        saliency_histogram(np.zeros((3, 3)), [[0, 1, 2]], np.ones(3))


# --------------------------------------------------------------------------- distances


@pytest.mark.parametrize("distance", [d2_distance, saliency_histogram_distance])
def test_distances_are_symmetric_zero_on_identical_and_check_lengths(distance):
    rng = np.random.default_rng(4)
    a, b = rng.random(16), rng.random(16)
    a, b = a / a.sum(), b / b.sum()
    assert distance(a, a) == 0.0
    assert distance(a, b) == distance(b, a) > 0
    assert isinstance(distance(a, b), float)
    with pytest.raises(ValueError, match="length"):
        distance(a, b[:-1])
    with pytest.raises(ValueError, match="one-dimensional"):
        distance(a[None], b[None])
    with pytest.raises(ValueError, match="NaN"):
        distance(np.where(np.arange(16) == 0, np.nan, a), b)


def test_distance_values():
    one_hot = np.eye(4)
    assert d2_distance(one_hot[0], one_hot[3]) == 2.0
    # EMD: moving all the mass by k bins of 4 costs k / 4 of the axis.
    assert saliency_histogram_distance(one_hot[0], one_hot[1]) == pytest.approx(0.25)
    assert saliency_histogram_distance(one_hot[0], one_hot[3]) == pytest.approx(0.75)
    # L1 (and chi-squared) cannot tell a one-bin shift from a shift across the axis; EMD can.
    assert d2_distance(one_hot[0], one_hot[1]) == d2_distance(one_hot[0], one_hot[3])
    with pytest.raises(ValueError, match="non-negative"):
        saliency_histogram_distance(-one_hot[0], one_hot[1])
    with pytest.raises(ValueError, match="positive sum"):
        saliency_histogram_distance(np.zeros(4), one_hot[1])
