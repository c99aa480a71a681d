"""Tests for the kernel boundary: Solid <-> manifold3d and its closed shells.

(The kernel precision that to_manifold sets is covered by test_products: on manifold3d 4 at
its default precision, runs, moulds and corners of seven families failed validation.)"""

from __future__ import annotations

import manifold3d
import numpy as np
import pytest

from workers.geometry.fabrication.solid import Solid, from_manifold, shells, to_manifold


def _cube_solid(size: float, offset: float = 0.0, name: str = "cube") -> Solid:
    return from_manifold(
        manifold3d.Manifold.cube((size, size, size)).translate((offset,) * 3), name
    )


def test_a_sealed_void_is_a_shell_of_negative_volume() -> None:
    outer = _cube_solid(10.0)
    inner = _cube_solid(2.0, offset=4.0)
    hollow = Solid(
        np.vstack([outer.vertices, inner.vertices]),
        np.vstack([outer.faces, inner.faces[:, ::-1] + len(outer.vertices)]),
        "hollow",
    )
    parts = sorted(shells(hollow), key=lambda part: part.volume)
    assert [len(part.faces) for part in parts] == [len(inner.faces), len(outer.faces)]
    assert parts[0].volume == pytest.approx(-8.0)
    assert parts[1].volume == pytest.approx(1000.0)
    # each shell keeps only its own vertices
    assert len(parts[0].vertices) == len(inner.vertices)
    # manifold3d 4 keeps the void inside its outer shell: the reason shells() exists
    assert len(to_manifold(hollow).decompose()) == 1


def test_one_closed_surface_is_one_shell() -> None:
    cube = _cube_solid(5.0)
    (only,) = shells(cube)
    np.testing.assert_array_equal(only.faces, cube.faces)
