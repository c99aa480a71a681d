"""The displacement reading of seed 001 §5.1 (workers.geometry.displacement_saliency).

What it must do that the literal reading does not: follow the surface, not the triangles.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import spearmanr

from synthetic.sheets import bent, interior, jittered_sheet
from workers.geometry.displacement_saliency import (
    MAX_SCALES,
    displacement_saliency,
    displacement_scales,
    stochastic_matrix,
)
from workers.geometry.saliency import READINGS, mesh_saliency
from workers.geometry.simplify import map_to_vertices, simplify


def test_a_flat_sheet_has_no_salient_point_whatever_its_triangles() -> None:
    v, f = jittered_sheet()
    flat = displacement_saliency(v, f)
    curved = displacement_saliency(bent(v), f)
    # the literal reading varies by about 30 % of its mean here (edge lengths only)
    literal = mesh_saliency(v, f, reading="literal")
    assert literal[interior(v)].std() / literal[interior(v)].mean() > 0.1
    assert np.abs(flat).max() < 1e-9 * curved.mean()


def test_a_bent_sheet_is_salient_where_it_bends() -> None:
    v, f = jittered_sheet()
    s = displacement_saliency(bent(v), f)
    x = v[:, 0]
    bend = (np.abs(x - 0.5) < 0.05) & interior(v, 0.1)
    flat = (np.abs(x - 0.5) > 0.3) & interior(v, 0.1)
    assert s[bend].min() > 5 * np.median(s[flat])
    # the literal reading does not see the bend: rolling the sheet leaves it nearly unchanged
    literal_flat = mesh_saliency(v, f, reading="literal")
    literal_bent = mesh_saliency(bent(v), f, reading="literal")
    assert np.corrcoef(literal_flat, literal_bent)[0, 1] > 0.9


def test_two_triangulations_of_one_surface_agree() -> None:
    a_v, a_f = jittered_sheet(seed=1)
    b_v, b_f = jittered_sheet(seed=2)
    a = displacement_saliency(bent(a_v), a_f)
    b = displacement_saliency(bent(b_v), b_f)
    on_b = map_to_vertices(b, bent(b_v), bent(a_v))
    keep = interior(a_v, 0.1)
    assert spearmanr(a[keep], on_b[keep])[0] > 0.8
    literal_a = mesh_saliency(bent(a_v), a_f, reading="literal")
    literal_b = mesh_saliency(bent(b_v), b_f, reading="literal")
    literal_on_b = map_to_vertices(literal_b, bent(b_v), bent(a_v))
    assert spearmanr(literal_a[keep], literal_on_b[keep])[0] < 0.5


def test_it_survives_a_ten_percent_simplification(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    full = displacement_saliency(v, f)
    small_v, small_f = simplify(v, f, target_faces=len(f) // 10)
    mapped = map_to_vertices(displacement_saliency(small_v, small_f), small_v, v)
    assert spearmanr(full, mapped)[0] > 0.6


@pytest.fixture
def sphere_with_bumps() -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=5)
    v = np.asarray(sphere.vertices)
    bumps = 1 + 0.08 * np.sin(6 * v[:, 0]) * np.sin(6 * v[:, 1]) * np.sin(6 * v[:, 2])
    return v * bumps[:, None], np.asarray(sphere.faces, dtype=np.int64)


def test_invariant_to_rigid_motion_and_scale(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    reference = displacement_saliency(v, f)
    angle = 0.7
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    moved = 250.0 * v @ rotation.T + [1e4, -3e3, 7.0]
    np.testing.assert_allclose(displacement_saliency(moved, f), reference, rtol=1e-6, atol=1e-9)


def test_k_follows_the_resolution_and_is_bounded(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    small_v, small_f = simplify(v, f, target_faces=len(f) // 10)
    fine, coarse = displacement_scales(v, f), displacement_scales(small_v, small_f)
    # ten times the vertices: about ten times the steps for the same patch (within QSlim's
    # uneven triangles)
    assert 5 <= fine / coarse <= 20
    assert coarse >= 2 and fine <= MAX_SCALES
    assert displacement_scales(v, f, max_scales=3) == 3


def test_rows_of_the_walk_are_distributions() -> None:
    v, f = jittered_sheet(10)
    walk = stochastic_matrix(v, f)
    np.testing.assert_allclose(np.asarray(walk.sum(axis=1)).ravel(), 1.0)
    assert (walk.data > 0).all()


def test_degenerate_input_gives_zeros() -> None:
    v, f = jittered_sheet(5)
    with_isolated = np.vstack([v, [[5.0, 5.0, 5.0]]])
    s = displacement_saliency(with_isolated, f)
    assert s[-1] == 0 and np.isfinite(s).all()
    assert (displacement_saliency(v, np.empty((0, 3), dtype=np.int64)) == 0).all()
    assert displacement_saliency(np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)).shape == (0,)
    point = np.zeros((3, 3))
    assert (displacement_saliency(point, np.array([[0, 1, 2]])) == 0).all()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"scales": 1}, "scales must be an integer >= 2"),
        ({"scales": 2.5}, "scales must be an integer >= 2"),
        ({"max_scales": True}, "max_scales"),
    ],
)
def test_bad_parameters_are_refused(kwargs, message) -> None:
    v, f = jittered_sheet(5)
    with pytest.raises(ValueError, match=message):
        displacement_saliency(v, f, **kwargs)


def test_mesh_saliency_dispatches_on_the_reading() -> None:
    v, f = jittered_sheet(12)
    curved = bent(v)
    assert set(READINGS) == {"diffusion", "displacement", "literal"}
    np.testing.assert_array_equal(
        mesh_saliency(curved, f, reading="displacement"), displacement_saliency(curved, f)
    )
    with pytest.raises(ValueError, match="reading must be one of"):
        mesh_saliency(curved, f, reading="cotangent")
    with pytest.raises(ValueError, match="threshold must be 0"):
        mesh_saliency(curved, f, reading="displacement", threshold=0.03)


def _reference(vertices: np.ndarray, faces: np.ndarray, scales: int) -> np.ndarray:
    """The reading in plain scipy.sparse products, written from the module notes."""
    centred = vertices - vertices.mean(axis=0)
    p = centred / np.sqrt((centred**2).sum(axis=1).mean())
    walk = stochastic_matrix(p, faces)
    face_normals = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    normals = np.zeros_like(p)
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normals)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    positions = walk @ p
    squares = walk @ (p**2).sum(axis=1)
    total = np.zeros(len(p))
    for _ in range(2, scales + 1):
        following = walk @ positions
        total += np.abs(((following - positions) * normals).sum(axis=1))
        positions, squares = following, walk @ squares
    return total / (squares - (positions**2).sum(axis=1))


def test_the_parallel_kernel_matches_plain_sparse_products(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    for scales in (2, 7):
        np.testing.assert_allclose(
            displacement_saliency(v, f, scales=scales), _reference(v, f, scales), rtol=1e-9
        )
