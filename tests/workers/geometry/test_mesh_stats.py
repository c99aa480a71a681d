"""Tests for workers.geometry.mesh_stats.describe_mesh on shapes with known answers."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tests.support import meshes
from tests.support.real_data import REAL_DATA
from workers.geometry.mesh_stats import DEGENERATE_AREA_FRACTION, MeshStats, describe_mesh

REAL_SCANS = REAL_DATA  # copied into the repository with their attribution


@pytest.mark.parametrize("divisions", [1, 3])
def test_closed_box_is_watertight_single_component(divisions):
    vertices, faces = meshes.box_mesh(divisions, size=(2.0, 3.0, 4.0))
    stats = describe_mesh(vertices, faces)
    assert stats.vertex_count == 6 * divisions**2 + 2
    assert stats.face_count == 12 * divisions**2
    assert stats.bbox_min == (0.0, 0.0, 0.0)
    assert stats.bbox_max == (2.0, 3.0, 4.0)
    assert stats.surface_area == pytest.approx(2 * (2 * 3 + 3 * 4 + 2 * 4))
    assert stats.is_watertight
    assert stats.component_count == 1
    assert stats.largest_component_faces == stats.face_count
    assert stats.boundary_edge_count == 0
    assert stats.nonmanifold_edge_count == 0
    assert stats.degenerate_face_count == 0
    assert stats.unreferenced_vertex_count == 0


def test_stats_are_plain_python_types():
    stats = describe_mesh(*meshes.box_mesh(1))
    assert isinstance(stats, MeshStats)
    for value in stats:
        if isinstance(value, tuple):
            assert all(type(c) is float for c in value) and len(value) == 3
        else:
            assert type(value) in (int, float, bool)


def test_box_missing_one_triangle_has_three_boundary_edges():
    vertices, faces = meshes.box_mesh(1)
    stats = describe_mesh(vertices, faces[1:])
    assert not stats.is_watertight
    assert stats.boundary_edge_count == 3
    assert stats.nonmanifold_edge_count == 0
    assert stats.component_count == 1


def test_box_missing_one_side_has_a_square_hole():
    vertices, faces = meshes.box_mesh(1)
    stats = describe_mesh(vertices, faces[2:])  # the first two triangles form one side
    assert stats.boundary_edge_count == 4
    assert not stats.is_watertight


def test_subdivided_box_missing_one_side():
    divisions = 3
    vertices, faces = meshes.box_mesh(divisions)
    per_side = 2 * divisions**2
    stats = describe_mesh(vertices, faces[per_side:])
    assert stats.boundary_edge_count == 4 * divisions
    assert stats.surface_area == pytest.approx(5.0)


def test_two_disjoint_boxes_are_two_components():
    vertices, faces = meshes.two_boxes()
    stats = describe_mesh(vertices, faces)
    assert stats.component_count == 2
    assert stats.largest_component_faces == 12
    assert stats.is_watertight  # each box is closed
    assert stats.bbox_max == (3.0, 1.0, 1.0)


def test_components_of_different_sizes():
    big_vertices, big_faces = meshes.box_mesh(2)
    small_vertices, small_faces = meshes.box_mesh(1)
    vertices = np.concatenate([small_vertices + 5, big_vertices])
    faces = np.concatenate([small_faces, big_faces + len(small_vertices)])
    stats = describe_mesh(vertices, faces)
    assert stats.component_count == 2
    assert stats.largest_component_faces == len(big_faces)


def test_faces_touching_at_one_vertex_are_one_component():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0]], float)
    faces = np.array([[0, 1, 2], [0, 3, 4]])
    stats = describe_mesh(vertices, faces)
    assert stats.component_count == 1
    assert stats.boundary_edge_count == 6


def test_three_faces_on_one_edge_is_nonmanifold():
    vertices, faces = meshes.fin_mesh()
    stats = describe_mesh(vertices, faces)
    assert stats.nonmanifold_edge_count == 1
    assert stats.boundary_edge_count == 6
    assert not stats.is_watertight
    assert stats.component_count == 1


def test_closed_box_with_duplicated_face_is_nonmanifold():
    vertices, faces = meshes.box_mesh(1)
    stats = describe_mesh(vertices, np.concatenate([faces, faces[:1]]))
    assert stats.nonmanifold_edge_count == 3
    assert not stats.is_watertight


def test_open_tube_has_two_boundary_loops():
    segments = 12
    vertices, faces = meshes.tube_mesh(segments=segments, rings=3)
    stats = describe_mesh(vertices, faces)
    assert stats.boundary_edge_count == 2 * segments
    assert stats.component_count == 1
    assert not stats.is_watertight


def test_unreferenced_vertices_are_counted_but_not_components():
    vertices, faces = meshes.box_mesh(1)
    isolated = np.array([[10.0, 0, 0], [-4.0, 0, 0], [0, 0, 7.0]])
    stats = describe_mesh(np.concatenate([vertices, isolated]), faces)
    assert stats.unreferenced_vertex_count == 3
    assert stats.component_count == 1
    assert stats.vertex_count == 11
    # the bounding box covers all vertices, referenced or not
    assert stats.bbox_min == (-4.0, 0.0, 0.0)
    assert stats.bbox_max == (10.0, 1.0, 7.0)


def test_degenerate_faces_repeated_index_and_zero_area():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 0, 0], [0.5, 0, 0]], dtype=np.float64)
    faces = np.array(
        [
            [0, 1, 2],  # fine
            [0, 0, 2],  # repeated index
            [0, 1, 3],  # collinear: zero area
            [1, 4, 0],  # collinear
        ]
    )
    stats = describe_mesh(vertices, faces)
    assert stats.degenerate_face_count == 3
    assert stats.surface_area == pytest.approx(0.5)


def test_tiny_but_proper_face_is_not_degenerate():
    vertices = np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0], [1.0, 1.0, 1.0]])
    stats = describe_mesh(vertices, np.array([[0, 1, 2]]))
    squared_diagonal = 3.0
    assert DEGENERATE_AREA_FRACTION * squared_diagonal < 0.5e-6  # the face's area
    assert stats.degenerate_face_count == 0


def test_faces_with_repeated_index_are_left_out_of_edge_statistics():
    # a collapsed triangle glued onto a closed box must not break watertightness
    vertices, faces = meshes.box_mesh(1)
    edge = faces[0, :2]
    collapsed = np.array([[edge[0], edge[0], edge[1]]])
    stats = describe_mesh(vertices, np.concatenate([faces, collapsed]))
    assert stats.is_watertight
    assert stats.degenerate_face_count == 1


def test_no_faces():
    vertices, _ = meshes.box_mesh(1)
    stats = describe_mesh(vertices, np.empty((0, 3), dtype=np.int64))
    assert stats.face_count == 0
    assert stats.component_count == 0
    assert stats.largest_component_faces == 0
    assert stats.unreferenced_vertex_count == 8
    assert not stats.is_watertight
    assert stats.surface_area == 0.0
    assert describe_mesh(vertices, []) == stats


def test_accepts_lists_and_other_numeric_dtypes():
    vertices, faces = meshes.box_mesh(1)
    from_lists = describe_mesh(vertices.tolist(), faces.tolist())
    from_narrow = describe_mesh(vertices.astype(np.float32), faces.astype(np.uint32))
    assert from_lists == describe_mesh(vertices, faces)
    assert from_narrow == from_lists


@pytest.mark.parametrize(
    ("vertices", "faces", "fragment"),
    [
        (np.zeros((4, 2)), [[0, 1, 2]], r"shape \(n, 3\)"),
        (np.zeros((0, 3)), [], "at least one vertex"),
        (np.array([[0, 0, 0], [1, 0, np.nan], [0, 1, 0]]), [[0, 1, 2]], "NaN"),
        (np.array([["a", "b", "c"]]), [[0, 0, 0]], "real numbers"),
        (np.zeros((4, 3)), [[0, 1, 2, 3]], r"shape \(m, 3\)"),
        (np.zeros((4, 3)), [[0.0, 1.0, 2.0]], "integer"),
        (np.zeros((4, 3)), [[0, 1, 4]], "vertex index 4"),
        (np.zeros((4, 3)), [[0, -1, 2]], "vertex index -1"),
    ],
)
def test_invalid_input_is_rejected_with_explicit_message(vertices, faces, fragment):
    with pytest.raises(ValueError, match=fragment):
        describe_mesh(vertices, faces)


def test_agrees_with_trimesh_on_an_irregular_mesh():
    vertices, faces = meshes.box_mesh(4)
    rng = np.random.default_rng(11)
    vertices = vertices + rng.normal(scale=0.02, size=vertices.shape)
    keep = rng.random(len(faces)) > 0.1  # punch holes
    faces = faces[keep]
    stats = describe_mesh(vertices, faces)
    reference = trimesh.Trimesh(vertices, faces, process=False)
    assert stats.surface_area == pytest.approx(reference.area, rel=1e-12)
    assert stats.is_watertight == reference.is_watertight
    boundary = trimesh.grouping.group_rows(reference.edges_sorted, require_count=1)
    assert stats.boundary_edge_count == len(boundary)
    np.testing.assert_array_equal(stats.bbox_min, reference.bounds[0])


@pytest.mark.skipif(not REAL_SCANS.is_dir(), reason=f"real scans not available at {REAL_SCANS}")
def test_real_scan_statistics_match_trimesh():
    from workers.geometry.mesh_io import load_mesh

    mesh = load_mesh(REAL_SCANS / "3dhop_laurana.ply", "ply")
    stats = describe_mesh(mesh.vertices, mesh.faces)
    reference = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert stats.vertex_count == 25_160 and stats.face_count == 50_000
    assert stats.surface_area == pytest.approx(reference.area, rel=1e-12)
    assert stats.is_watertight is False  # an open scan
    boundary = trimesh.grouping.group_rows(reference.edges_sorted, require_count=1)
    assert stats.boundary_edge_count == len(boundary)
    assert stats.component_count == reference.body_count
