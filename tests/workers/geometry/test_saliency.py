"""Tests for workers.geometry.saliency: Algorithm 1 of seed 001 §5.1, the literal reading.

The numba kernel is checked against a dense numpy implementation of the algorithm written
here from the paper, literally (full n x n matrices), on small meshes.
"""

from __future__ import annotations

from functools import partial

import numpy as np
import pytest
import trimesh

from synthetic import MouldingSpec, generate_moulding
from workers.geometry.saliency import (
    DEFAULT_SCALES,
    DEFAULT_THRESHOLD,
    difference_maps,
    log_saliency,
    mesh_saliency,
    stochastic_laplacian,
)

# Everything here is the literal reading; the displacement reading has its own test module.
literal_saliency = partial(mesh_saliency, reading="literal")

# --------------------------------------------------------------------------- reference


def dense_lhat(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """L̂ = |D - W| as a dense matrix, edges from the faces, zero-length edges floored."""
    n = len(vertices)
    adjacency = np.zeros((n, n), dtype=bool)
    for face in faces:
        for a, b in ((face[0], face[1]), (face[1], face[2]), (face[2], face[0])):
            if a != b:
                adjacency[a, b] = adjacency[b, a] = True
    i, j = np.nonzero(np.triu(adjacency, 1))
    lengths = np.linalg.norm(vertices[i] - vertices[j], axis=1)
    median = np.median(lengths) if len(lengths) else 0.0
    if median == 0.0 and (lengths > 0).any():
        median = np.median(lengths[lengths > 0])
    w = np.zeros((n, n))
    if median > 0:
        w[i, j] = 1.0 / np.maximum(lengths**2, (1e-3 * median) ** 2)
    else:
        w[i, j] = 1.0
    w = w + w.T
    laplacian = np.diag(w.sum(axis=1)) - w
    return np.abs(laplacian)


def row_normalise(m: np.ndarray) -> np.ndarray:
    s = m.sum(axis=1, keepdims=True)
    return np.divide(m, s, out=np.zeros_like(m), where=s > 0)


def dense_saliency(vertices: np.ndarray, faces: np.ndarray, scales: int, threshold: float):
    """Algorithm 1 with dense matrices: F(1) = 𝓛; F(k) = [F(k-1) L̂]_r, entries < λ zeroed."""
    lhat = dense_lhat(vertices, faces)
    previous = row_normalise(lhat)
    saliency = np.zeros(len(vertices))
    for _ in range(2, scales + 1):
        current = row_normalise(previous @ lhat)
        current[current < threshold] = 0.0
        saliency += np.abs(current - previous).sum(axis=1)
        previous = current
    return saliency


# --------------------------------------------------------------------------- meshes


def _moulding(target: int = 500, **spec: object) -> trimesh.Trimesh:
    g = generate_moulding(MouldingSpec(pattern="egg-and-dart", target_vertices=target, **spec))  # type: ignore[arg-type]
    return trimesh.Trimesh(g.vertices, g.faces, process=False)


def _with_duplicate_vertex() -> tuple[np.ndarray, np.ndarray]:
    """An icosphere where one vertex has a coincident twin joined to it by a face."""
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v, f = sphere.vertices.copy(), sphere.faces.copy()
    twin = len(v)
    v = np.vstack([v, v[0]])
    neighbour = f[np.any(f == 0, axis=1)][0]
    other = [x for x in neighbour if x != 0][0]
    f = np.vstack([f, [0, twin, other], [0, 5, 5]])  # a zero-length edge; a degenerate face
    return v, f


def _with_isolated_vertex() -> tuple[np.ndarray, np.ndarray]:
    sphere = trimesh.creation.icosphere(subdivisions=1)
    v = np.vstack([sphere.vertices, [[5.0, 5.0, 5.0]]])  # referenced by no face
    return v, sphere.faces


MESHES = {
    "moulding": lambda: (lambda m: (m.vertices, m.faces))(_moulding(500)),
    "icosphere": lambda: (lambda m: (m.vertices, m.faces))(trimesh.creation.icosphere(2)),
    "duplicate vertex": _with_duplicate_vertex,
    "isolated vertex": _with_isolated_vertex,
}


# --------------------------------------------------------------------------- correctness


@pytest.mark.parametrize("name", list(MESHES))
@pytest.mark.parametrize(
    "scales, threshold", [(2, 0.0), (DEFAULT_SCALES, DEFAULT_THRESHOLD), (6, 1e-3), (4, 0.1)]
)
def test_matches_the_dense_reference(name: str, scales: int, threshold: float) -> None:
    vertices, faces = MESHES[name]()
    expected = dense_saliency(vertices, faces, scales, threshold)
    got = literal_saliency(vertices, faces, scales=scales, threshold=threshold)
    assert got.shape == (len(vertices),) and got.dtype == np.float64
    assert np.abs(got - expected).max() <= 1e-9 * expected.max()


def test_the_moulding_reference_mesh_is_of_a_useful_size() -> None:
    vertices, _ = MESHES["moulding"]()
    assert 400 <= len(vertices) <= 1500


def test_difference_maps_sum_to_the_saliency() -> None:
    vertices, faces = MESHES["icosphere"]()
    maps = difference_maps(vertices, faces, scales=5, threshold=1e-3)
    assert maps.shape == (len(vertices), 4)
    saliency = literal_saliency(vertices, faces, scales=5, threshold=1e-3)
    np.testing.assert_allclose(maps.sum(axis=1), saliency, rtol=1e-14)


def test_laplacian_is_the_absolute_weighted_laplacian() -> None:
    vertices, faces = _with_duplicate_vertex()
    lhat = stochastic_laplacian(vertices, faces)
    dense = dense_lhat(vertices, faces)
    assert lhat.shape == dense.shape
    np.testing.assert_allclose(lhat.toarray(), dense, rtol=1e-12)
    assert np.isfinite(lhat.data).all() and (lhat.data > 0).all()
    assert abs(lhat - lhat.T).max() == 0
    off = lhat.toarray() - np.diag(lhat.diagonal())
    np.testing.assert_allclose(lhat.diagonal(), off.sum(axis=1), rtol=1e-12)  # L̂ = D + W
    # the zero-length edge is floored at (1e-3 x median edge length)^2, not infinite
    twin = len(vertices) - 1
    assert lhat[0, twin] == pytest.approx(dense[0, twin], rel=1e-12)


def test_isolated_vertices_have_empty_rows_and_zero_saliency() -> None:
    vertices, faces = _with_isolated_vertex()
    lhat = stochastic_laplacian(vertices, faces)
    assert lhat[len(vertices) - 1].nnz == 0
    s = literal_saliency(vertices, faces)
    assert s[-1] == 0.0 and (s[:-1] > 0).all() and np.isfinite(s).all()
    # no faces at all: every vertex is isolated
    assert (literal_saliency(vertices, np.empty((0, 3), dtype=int)) == 0).all()
    assert literal_saliency(np.empty((0, 3)), np.empty((0, 3), dtype=int)).shape == (0,)


def test_duplicate_faces_and_edges_count_once() -> None:
    mesh = _moulding(300)
    faces = mesh.faces
    doubled = np.vstack([faces, faces[::-1], faces[:50, ::-1]])  # repeated, and flipped
    np.testing.assert_array_equal(
        literal_saliency(mesh.vertices, doubled), literal_saliency(mesh.vertices, faces)
    )


def test_all_coincident_vertices_give_equal_weights() -> None:
    vertices = np.zeros((4, 3))
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    lhat = stochastic_laplacian(vertices, faces).toarray()
    assert np.isfinite(lhat).all()
    expected = dense_saliency(vertices, faces, DEFAULT_SCALES, DEFAULT_THRESHOLD)
    np.testing.assert_allclose(literal_saliency(vertices, faces), expected, rtol=1e-12)


def test_block_size_and_threads_do_not_change_the_result() -> None:
    mesh = _moulding(3000)
    reference = literal_saliency(mesh.vertices, mesh.faces, threads=1)
    for block_rows in (1, 7, 256, 10**6):
        for threads in (1, 2, 64):
            got = literal_saliency(
                mesh.vertices, mesh.faces, block_rows=block_rows, threads=threads
            )
            np.testing.assert_array_equal(got, reference)


def test_invariant_to_rigid_motion_and_uniform_scale() -> None:
    mesh = _moulding(2000)
    reference = literal_saliency(mesh.vertices, mesh.faces)
    rng = np.random.default_rng(11)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for scale in (1.0, 3.7, 1e-3, 250.0):
        moved = scale * (mesh.vertices @ rotation.T) + rng.uniform(-500, 500, 3)
        got = literal_saliency(moved, mesh.faces)
        assert np.abs(got - reference).max() <= 1e-9 * reference.max()


# --------------------------------------------------------------------------- behaviour


def _relief_masks(kind: str, target: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vertices, faces, ornament mask (relief > 10 % of the depth) and plain mask.

    A twin with ``relief_mm=1e-6`` has the same samples undisplaced, so the difference is
    each vertex's relief. Plain: a moulding's faces more than 2 mm above or below the band;
    a mould's flat rims (y = 0) more than 3 edge lengths from the cavity.
    """
    spec = dict(kind=kind, pattern="egg-and-dart", target_vertices=target)
    g = generate_moulding(MouldingSpec(**spec))  # type: ignore[arg-type]
    flat = generate_moulding(MouldingSpec(**spec, relief_mm=1e-6)).vertices  # type: ignore[arg-type]
    relief = np.linalg.norm(g.vertices - flat, axis=1)
    ornament = relief > 0.1 * g.truth["relief_mm"]
    if kind == "mould":
        from scipy.spatial import cKDTree

        on_rim = np.abs(flat[:, 1]) < 1e-9
        edge = np.median(np.linalg.norm(flat[g.faces[:, 0]] - flat[g.faces[:, 1]], axis=1))
        dist, _ = cKDTree(flat[~on_rim]).query(flat[on_rim])
        plain = np.zeros(len(flat), dtype=bool)
        plain[np.flatnonzero(on_rim)[dist > 3 * edge]] = True
    else:
        z = flat[:, 2]
        plain = (z < z[relief > 0].min() - 2.0) | (z > z[relief > 0].max() + 2.0)
    return g.vertices, g.faces, ornament, plain


def test_egg_and_dart_lights_up() -> None:
    # measured (docs/saliency.md): ornament / plain mean 1.31, top-tenth lift 2.8
    vertices, faces, ornament, plain = _relief_masks("moulding", 40_000)
    s = literal_saliency(vertices, faces)
    assert ornament.sum() > 1000 and plain.sum() > 5000
    assert s[ornament].mean() > 1.2 * s[plain].mean()
    # the most salient tenth of the mesh is ornament far more often than chance
    top = s >= np.quantile(s, 0.9)
    assert (ornament & top).sum() / top.sum() > 2.0 * ornament.mean()


def test_a_moulds_flat_rims_stay_low() -> None:
    # measured (docs/saliency.md): rim / ornament mean 0.80
    vertices, faces, ornament, rims = _relief_masks("mould", 40_000)
    s = literal_saliency(vertices, faces)
    assert rims.sum() > 5000
    assert s[rims].mean() < 0.9 * s[ornament].mean()
    assert np.median(s[rims]) < np.median(s[ornament])


def test_log_saliency_is_safe_for_zeros() -> None:
    vertices, faces = _with_isolated_vertex()
    s = literal_saliency(vertices, faces)
    shown = log_saliency(s)
    assert np.isfinite(shown).all()
    np.testing.assert_allclose(shown[:-1], np.log(s[:-1]))
    assert shown[-1] == pytest.approx(np.log(s[:-1].min()))
    assert (log_saliency(np.zeros(3)) == 0).all()
    with pytest.raises(ValueError):
        log_saliency(np.array([1.0, -1.0]))
    with pytest.raises(ValueError):
        log_saliency(np.ones((2, 2)))
    with pytest.raises(ValueError):
        log_saliency(np.array([np.nan]))


# --------------------------------------------------------------------------- validation

_V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
_F = np.array([[0, 1, 2], [1, 3, 2]])


@pytest.mark.parametrize(
    "vertices, faces, kwargs, message",
    [
        (_V[:, :2], _F, {}, "vertices must have shape"),
        (_V[None], _F, {}, "vertices must have shape"),
        (np.where(_V == 1, np.nan, _V), _F, {}, "finite"),
        (_V.astype(str), _F, {}, "numeric"),
        (_V, _F[:, :2], {}, "faces must have shape"),
        (_V, _F.astype(float), {}, "integer"),
        (_V, _F + 2, {}, r"face indices must lie in \[0, 4\)"),
        (_V, _F - 1, {}, "face indices"),
        (_V, _F, {"scales": 1}, "at least 2"),
        (_V, _F, {"scales": 2.5}, "scales must be an integer"),
        (_V, _F, {"threshold": -0.1}, r"threshold \(λ\) must lie in \[0, 1\)"),
        (_V, _F, {"threshold": 1.0}, "threshold"),
        (_V, _F, {"threshold": float("nan")}, "threshold"),
        (_V, _F, {"block_rows": 0}, "block_rows"),
        (_V, _F, {"threads": 0}, "threads"),
    ],
)
def test_bad_input_is_refused_with_a_reason(vertices, faces, kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        literal_saliency(vertices, faces, **kwargs)


def test_laplacian_validates_too() -> None:
    with pytest.raises(ValueError, match="face indices"):
        stochastic_laplacian(_V, _F + 5)
