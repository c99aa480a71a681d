"""The analysis's working mesh (workers.geometry.decimate): welded soups, clustered giants."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from synthetic import MouldingSpec, generate_moulding
from workers.geometry.analysis import analyse_mesh
from workers.geometry.decimate import cluster_decimate, weld_exact, working_mesh


def _soup(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What an STL file holds: every face's corners stored apart."""
    return vertices[faces].reshape(-1, 3), np.arange(3 * len(faces)).reshape(-1, 3)


def test_welding_a_soup_gives_back_the_shared_vertices() -> None:
    sphere = trimesh.creation.icosphere(subdivisions=3)
    soup_v, soup_f = _soup(np.asarray(sphere.vertices), np.asarray(sphere.faces))
    welded = weld_exact(soup_v, soup_f)
    assert len(welded.vertices) == len(sphere.vertices) and len(welded.faces) == len(sphere.faces)
    np.testing.assert_array_equal(welded.vertices[welded.inverse], soup_v)
    np.testing.assert_array_equal(welded.vertices[welded.faces], soup_v[soup_f])
    assert trimesh.Trimesh(welded.vertices, welded.faces, process=False).is_watertight


def test_welding_keeps_a_clean_mesh_as_it_is() -> None:
    g = generate_moulding(MouldingSpec(target_vertices=3_000))
    welded = weld_exact(g.vertices, g.faces)
    np.testing.assert_array_equal(welded.vertices, g.vertices)
    np.testing.assert_array_equal(welded.faces, g.faces)
    np.testing.assert_array_equal(welded.inverse, np.arange(len(g.vertices)))


def test_welding_drops_faces_that_collapse_or_repeat() -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2], [0, 2, 1], [0, 2, 3], [1, 0, 3]])
    welded = weld_exact(v, f)
    assert len(welded.vertices) == 3
    assert welded.faces.tolist() == [[0, 1, 2]]  # (0, 2, 1) is the same triangle; (0, 2, 2) none


def test_clustering_reaches_about_the_target_and_maps_every_vertex() -> None:
    g = generate_moulding(MouldingSpec(target_vertices=40_000))
    soup_v, soup_f = _soup(g.vertices, g.faces)
    out = cluster_decimate(soup_v, soup_f, 20_000)
    assert out.method == "clustered" and out.cell > 0
    assert 10_000 <= len(out.faces) <= 30_000
    assert out.inverse.shape == (len(soup_v),) and out.inverse.max() == len(out.vertices) - 1
    # every vertex is within one cell diagonal of its cluster's centre
    assert np.linalg.norm(out.vertices[out.inverse] - soup_v, axis=1).max() <= np.sqrt(3) * out.cell
    with pytest.raises(ValueError, match="target_faces"):
        cluster_decimate(soup_v, soup_f, 1)
    assert working_mesh(g.vertices, g.faces, max_faces=len(g.faces)).method == "welded"


def test_an_stl_soup_is_analysed_like_the_same_mesh_with_shared_vertices() -> None:
    g = generate_moulding(MouldingSpec(target_vertices=6_000, repeats=3))
    shared = analyse_mesh(g.vertices, g.faces, viewpoints=24)
    soup_v, soup_f = _soup(g.vertices, g.faces)
    soup = analyse_mesh(soup_v, soup_f, viewpoints=24)
    assert soup.summary["working_mesh"]["vertices"] == len(g.vertices)
    # the same up to round-off (the welded vertices come in another order)
    expected = shared.saliency[g.faces.ravel()]
    np.testing.assert_allclose(soup.saliency, expected, rtol=1e-9, atol=1e-9 * expected.max())
    assert soup.summary["up_axis"] == shared.summary["up_axis"]


def test_a_mesh_above_the_budget_is_clustered_before_the_analysis() -> None:
    g = generate_moulding(MouldingSpec(target_vertices=30_000))
    out = analyse_mesh(g.vertices, g.faces, viewpoints=24, whole_mesh_faces=20_000)
    working = out.summary["working_mesh"]
    assert working["method"] == "clustered" and working["faces"] < len(g.faces)
    assert out.saliency.shape == (len(g.vertices),) and np.isfinite(out.saliency).all()
    assert out.saliency.std() > 0
