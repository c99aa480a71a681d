"""`degenerate_surface`: faces that cover nothing, told apart, on any scale."""

from __future__ import annotations

import numpy as np
import pytest

from tests.support.meshes import box_mesh
from workers.geometry.mesh_check import degenerate_surface
from workers.geometry.mesh_stats import describe_mesh


def _reason(vertices: np.ndarray, faces: np.ndarray) -> str | None:
    return degenerate_surface(vertices, faces, describe_mesh(vertices, faces).surface_area)


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e6])
def test_a_real_surface_passes_at_any_scale(scale: float) -> None:
    vertices, faces = box_mesh(2)
    assert _reason(vertices * scale, faces) is None


def test_collapsed_faces_are_told_apart() -> None:
    one_point = np.ones((4, 3))
    line = np.outer(np.arange(4.0), [1.0, 2.0, 3.0])
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    faces = np.array([[0, 1, 2], [1, 2, 3]])
    assert "one point" in str(_reason(one_point, faces))
    assert "one line" in str(_reason(line, faces))
    assert "zero area" in str(_reason(flat, np.array([[0, 1, 1], [2, 3, 3]])))
    assert _reason(flat, faces) is None  # a flat square is a surface
    assert _reason(one_point, np.zeros((0, 3), dtype=int)) is None  # a point cloud: elsewhere
