"""Segmentation on meshes a CAD tool makes (issue 18): few long thin triangles and large flat
faces. The CAD pieces of ``synthetic/cad_ornament.py`` have a known period; the settings
before issue 18 (registration on vertices, no axial-shift candidates) found none of the dentil
or fret pieces, the current ones must find each within 2 % and cut no negative."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from synthetic.cad_ornament import CAD_FAMILIES, cad_negatives, cad_ornament
from workers.geometry.segmentation import SegmentationParams, segment_motif
from workers.geometry.segmentation.registration import surface_cloud

BEFORE = SegmentationParams(surface_registration=False, axial_candidates=False)


@pytest.mark.parametrize("family", sorted(CAD_FAMILIES))
def test_cad_pieces_are_closed_with_a_known_repeat(family: str) -> None:
    straight = cad_ornament(family, 5, 40.0)
    mesh = trimesh.Trimesh(straight.vertices, straight.faces, process=False)
    assert mesh.is_watertight and mesh.volume > 0
    assert np.ptp(straight.vertices[:, 0]) == pytest.approx(5 * 40.0, rel=1e-6)
    posed = cad_ornament(family, 5, 40.0, pose_seed=3)
    assert np.linalg.norm(posed.axis) == pytest.approx(1.0)
    # the same solid turned: lengths along the stated axis are kept
    along = posed.vertices @ posed.axis
    assert np.ptp(along) == pytest.approx(np.ptp(straight.vertices[:, 0]), rel=1e-6)


def test_unknown_family_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown CAD family"):
        cad_ornament("volute", 5, 40.0)


@pytest.mark.parametrize(("family", "repeats", "period"), [("dentil", 7, 60.0), ("fret", 5, 40.0)])
def test_sparse_cad_ornament_is_segmented(family: str, repeats: int, period: float) -> None:
    piece = cad_ornament(family, repeats, period, pose_seed=11)
    assert len(piece.faces) < 500  # a CAD exporter's few triangles
    before = segment_motif(piece.vertices, piece.faces, params=BEFORE)
    assert not before.found  # the gap this issue closes
    result = segment_motif(piece.vertices, piece.faces)
    assert result.found, result.message
    assert result.period == pytest.approx(period, rel=0.02)
    assert abs(abs(result.axis @ piece.axis) - 1.0) < 1e-3
    assert result.path in ("descriptor-ransac", "axial-shift")
    assert result.diagnostics["chosen"]["path"] == result.path
    # the cut is one period long along the axis
    along = (result.motif_vertices - result.anchor_point) @ result.axis
    assert np.ptp(along) == pytest.approx(result.period, rel=1e-6)


def test_cad_negatives_are_not_cut() -> None:
    for piece in cad_negatives():
        result = segment_motif(piece.vertices, piece.faces)
        assert not result.found, (piece.name, result.message)
        assert result.path == "" and result.motif_faces.shape == (0, 3)


def test_surface_cloud_spreads_by_area() -> None:
    # two triangles of area 0.5 and 1.5, one of none
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [3, 1, 0], [2, 0, 0.0]])
    vertices[4] = [3.0, 3.0, 0.0]
    faces = np.array([[0, 1, 2], [5, 3, 4], [0, 0, 1]])
    points, normals = surface_cloud(vertices, faces, 4000, seed=1)
    assert points.shape == normals.shape == (4000, 3)
    assert np.allclose(points[:, 2], 0.0) and np.allclose(np.abs(normals[:, 2]), 1.0)
    on_first = (points[:, 0] <= 1.0) & (points[:, 0] + points[:, 1] <= 1.0 + 1e-9)
    assert on_first.mean() == pytest.approx(0.25, abs=0.01)  # stratified: close to exact
    again, _ = surface_cloud(vertices, faces, 4000, seed=1)
    assert np.array_equal(points, again)
    empty, _ = surface_cloud(vertices, faces[2:], 10, seed=1)
    assert empty.shape == (0, 3)


def test_registration_points_are_bounded() -> None:
    with pytest.raises(ValueError, match="registration_points"):
        SegmentationParams(registration_points=10)
