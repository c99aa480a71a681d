"""The diffusion reading of seed 001 §5.1 (workers.geometry.diffusion_saliency), the default.

What it must do that the other readings do not: give one answer for one surface, whatever
its triangles (Fig. 8), and read as curvature at the patch's scale.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.stats import spearmanr

from synthetic.sheets import bent, interior, jittered_sheet
from workers.geometry.diffusion_saliency import (
    STEPS,
    TIME_FRACTION,
    cotangent_laplacian,
    diffusion_saliency,
)
from workers.geometry.saliency import DEFAULT_READING, mesh_saliency
from workers.geometry.simplify import map_to_vertices, simplify


@pytest.fixture(scope="module")
def sphere_with_bumps() -> tuple[np.ndarray, np.ndarray]:
    sphere = trimesh.creation.icosphere(subdivisions=5)
    v = np.asarray(sphere.vertices)
    bumps = 1 + 0.08 * np.sin(6 * v[:, 0]) * np.sin(6 * v[:, 1]) * np.sin(6 * v[:, 2])
    return v * bumps[:, None], np.asarray(sphere.faces, dtype=np.int64)


def test_it_is_the_default_reading(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    assert DEFAULT_READING == "diffusion"
    np.testing.assert_array_equal(mesh_saliency(v, f), diffusion_saliency(v, f))
    np.testing.assert_array_equal(mesh_saliency(v, f, scales=4), diffusion_saliency(v, f, steps=4))


def test_a_flat_sheet_has_no_salient_point_and_a_bent_one_rises_in_the_bend() -> None:
    v, f = jittered_sheet()
    flat = diffusion_saliency(v, f)
    curved = diffusion_saliency(bent(v), f)
    assert np.abs(flat).max() < 1e-9 * curved.mean()
    x = v[:, 0]
    bend = (np.abs(x - 0.5) < 0.05) & interior(v, 0.1)
    plain = (np.abs(x - 0.5) > 0.3) & interior(v, 0.1)
    assert curved[bend].min() > 5 * np.median(curved[plain])


def test_a_sphere_reads_as_its_curvature() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=7.0)
    s = diffusion_saliency(sphere.vertices, sphere.faces)
    # units of the inverse RMS radius, which is the sphere's radius: |H| = 1
    assert abs(s.mean() - 1.0) < 0.05
    assert s.std() / s.mean() < 0.01


def test_two_triangulations_of_one_surface_agree_where_the_walk_on_the_graph_does_less() -> None:
    a_v, a_f = jittered_sheet(seed=1)
    b_v, b_f = jittered_sheet(seed=2)
    keep = interior(a_v, 0.1)

    def agreement(reading: str) -> float:
        a = mesh_saliency(bent(a_v), a_f, reading=reading)
        b = mesh_saliency(bent(b_v), b_f, reading=reading)
        return spearmanr(a[keep], map_to_vertices(b, bent(b_v), bent(a_v))[keep])[0]

    diffusion = agreement("diffusion")
    assert diffusion > 0.95
    assert diffusion > agreement("displacement")


def test_it_survives_a_ten_percent_simplification(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    small_v, small_f = simplify(v, f, target_faces=len(f) // 10)

    def survival(reading: str) -> float:
        full = mesh_saliency(v, f, reading=reading)
        small = mesh_saliency(small_v, small_f, reading=reading)
        return spearmanr(full, map_to_vertices(small, small_v, v))[0]

    diffusion = survival("diffusion")
    assert diffusion > 0.9
    assert diffusion > survival("displacement")


def test_invariant_to_rigid_motion_and_scale(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    reference = diffusion_saliency(v, f)
    angle = 0.7
    rotation = np.array(
        [[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]]
    )
    moved = 250.0 * v @ rotation.T + [1e4, -3e3, 7.0]
    np.testing.assert_allclose(diffusion_saliency(moved, f), reference, rtol=1e-6, atol=1e-9)


def test_a_large_mesh_goes_through_a_clustering_and_agrees_with_the_direct_solve(
    sphere_with_bumps,
) -> None:
    v, f = sphere_with_bumps
    direct = diffusion_saliency(v, f)
    coarse = diffusion_saliency(v, f, direct_vertices=2_000)
    assert not np.array_equal(direct, coarse)
    assert spearmanr(direct, coarse)[0] > 0.9


def test_the_cotangent_laplacian_is_a_stiffness_matrix(sphere_with_bumps) -> None:
    v, f = sphere_with_bumps
    stiffness, mass = cotangent_laplacian(v, f)
    assert abs(stiffness - stiffness.T).max() < 1e-12
    np.testing.assert_allclose(stiffness @ np.ones(len(v)), 0.0, atol=1e-9)
    area = trimesh.Trimesh(v, f, process=False).area
    assert mass.sum() == pytest.approx(area, rel=1e-12)
    # the Dirichlet energy of any field is >= 0 (PSD), here of random ones
    fields = np.random.default_rng(0).normal(size=(len(v), 5))
    assert (np.einsum("ij,ij->j", fields, stiffness @ fields) > 0).all()


def _reference(vertices: np.ndarray, faces: np.ndarray, steps: int) -> np.ndarray:
    """The reading with dense matrices, written from the module notes."""
    centred = vertices - vertices.mean(axis=0)
    p = centred / np.sqrt((centred**2).sum(axis=1).mean())
    stiffness, mass = cotangent_laplacian(p, faces)
    area = mass.sum()
    tau = TIME_FRACTION * area / steps
    heat = np.linalg.solve(np.diag(mass) + tau * stiffness.toarray(), np.diag(mass))
    np.testing.assert_allclose(heat.sum(axis=1), 1.0)  # a row-stochastic matrix
    face_normals = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
    normals = np.zeros_like(p)
    for corner in range(3):  # area-weighted
        np.add.at(normals, faces[:, corner], face_normals)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    positions = [p]
    for _ in range(steps):
        positions.append(heat @ positions[-1])
    weighted = sum(
        np.abs(((positions[k] - positions[k - 1]) * normals).sum(axis=1)) / (2 * tau) / k
        for k in range(2, steps + 1)
    )
    return weighted / sum(1 / k for k in range(2, steps + 1))


def test_it_matches_a_dense_implementation_of_the_notes() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3)
    v = np.asarray(sphere.vertices) * (1 + 0.1 * np.asarray(sphere.vertices)[:, :1] ** 2)
    f = np.asarray(sphere.faces, dtype=np.int64)
    for steps in (2, STEPS):
        np.testing.assert_allclose(
            diffusion_saliency(v, f, steps=steps), _reference(v, f, steps), rtol=1e-8
        )


def test_cad_style_triangles_and_degenerate_faces_give_finite_curvature() -> None:
    import manifold3d

    # a block with seven bored holes, by booleans: long thin triangles between few vertices,
    # as a CAD export has them
    solid = manifold3d.Manifold.cube([300.0, 40.0, 30.0])
    for k in range(7):
        hole = manifold3d.Manifold.cylinder(40.0, 6.0, 6.0, 48).translate([25.0 + 40 * k, 20, -5])
        solid = solid - hole
    mesh = solid.to_mesh()
    v = np.asarray(mesh.vert_properties)[:, :3].astype(np.float64)
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    # plus a zero-area face and a duplicate face, as exporters leave them
    f = np.vstack([f, [f[0, 0], f[0, 0], f[0, 1]], f[1]])
    s = diffusion_saliency(v, f)
    assert np.isfinite(s).all() and (s >= 0).all()
    radial = np.hypot(v[:, 0] - (25.0 + 40 * np.round((v[:, 0] - 25) / 40)), v[:, 1] - 20)
    on_holes = np.abs(radial - 6.0) < 0.1
    assert on_holes.sum() > 300
    assert np.median(s[on_holes]) > 0


def test_degenerate_input_gives_zeros() -> None:
    v, f = jittered_sheet(5)
    with_isolated = np.vstack([v, [[5.0, 5.0, 5.0]]])
    s = diffusion_saliency(with_isolated, f)
    assert s[-1] == 0 and np.isfinite(s).all()
    assert (diffusion_saliency(v, np.empty((0, 3), dtype=np.int64)) == 0).all()
    assert diffusion_saliency(np.empty((0, 3)), np.empty((0, 3), dtype=np.int64)).shape == (0,)
    assert (diffusion_saliency(np.zeros((3, 3)), np.array([[0, 1, 2]])) == 0).all()
    collinear = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    assert (diffusion_saliency(collinear, np.array([[0, 1, 2]])) == 0).all()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"steps": 1}, "steps must be an integer >= 2"),
        ({"steps": 2.5}, "steps must be an integer >= 2"),
        ({"direct_vertices": True}, "direct_vertices"),
    ],
)
def test_bad_parameters_are_refused(kwargs, message) -> None:
    v, f = jittered_sheet(5)
    with pytest.raises(ValueError, match=message):
        diffusion_saliency(v, f, **kwargs)
