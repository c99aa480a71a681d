"""Sheets with a known saliency: a flat square on a jittered, Delaunay-triangulated grid
(the right saliency is constant, whatever the triangles), and the same sheet smoothly bent
(salient where it bends only). Used by the saliency tests and ``bench/bench_fig8.py``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

__all__ = ["bent", "interior", "jittered_sheet"]


def jittered_sheet(n: int = 60, seed: int = 0, jitter: float = 0.35) -> tuple[np.ndarray, ...]:
    """A unit square sampled on a jittered grid, Delaunay-triangulated: irregular triangles."""
    rng = np.random.default_rng(seed)
    u, w = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    xy = np.column_stack([u.ravel(), w.ravel()])
    inner = (xy > 0).all(axis=1) & (xy < 1).all(axis=1)
    xy[inner] += rng.uniform(-jitter, jitter, (inner.sum(), 2)) / (n - 1)
    faces = Delaunay(xy).simplices.astype(np.int64)
    return np.column_stack([xy, np.zeros(len(xy))]), faces


def bent(vertices: np.ndarray) -> np.ndarray:
    """The sheet with a smooth bend across x = 0.5 (flat on both sides)."""
    out = vertices.copy()
    out[:, 2] = 0.15 * np.tanh((vertices[:, 0] - 0.5) / 0.05)
    return out


def interior(vertices: np.ndarray, margin: float = 0.15) -> np.ndarray:
    """The vertices at least ``margin`` inside the unit square (away from its boundary)."""
    inside = (vertices[:, :2] > margin) & (vertices[:, :2] < 1 - margin)
    return np.asarray(inside.all(axis=1))
