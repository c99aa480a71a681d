"""Measures of a triangle mesh the saliency readings share: the mesh scaled to a unit RMS
radius, its area-weighted vertex normals, its area and its mean squared side length."""

from __future__ import annotations

import numpy as np
from numba import njit

from workers.geometry.mesh_check import checked_faces, checked_vertices

__all__ = ["surface_measures", "unit_mesh"]


@njit(cache=True)
def surface_measures(p: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Area-weighted unit vertex normals, the surface area, and the mean squared side length
    (each face's three sides), in one pass over the faces.

    Parameters
    ----------
    p : (n, 3) float64
    f : (m, 3) int64, valid indices

    Returns
    -------
    normals : (n, 3) float64
        Unit length; zero where a vertex's faces have no area.
    area : float
    mean_squared_side : float
        0 for a mesh without faces.

    The normals equal those of :func:`workers.geometry.render.camera.vertex_normals` (bit for
    bit on a 1.1 M-vertex moulding); this pass takes 0.03 s there, the numpy version 0.44 s
    for the normals alone.
    """
    normals = np.zeros_like(p)
    area2 = 0.0
    squared = 0.0
    for t in range(f.shape[0]):
        a, b, c = f[t, 0], f[t, 1], f[t, 2]
        u0, u1, u2 = p[b, 0] - p[a, 0], p[b, 1] - p[a, 1], p[b, 2] - p[a, 2]
        w0, w1, w2 = p[c, 0] - p[a, 0], p[c, 1] - p[a, 1], p[c, 2] - p[a, 2]
        n0, n1, n2 = u1 * w2 - u2 * w1, u2 * w0 - u0 * w2, u0 * w1 - u1 * w0
        area2 += np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        d0, d1, d2 = w0 - u0, w1 - u1, w2 - u2
        squared += u0 * u0 + u1 * u1 + u2 * u2 + w0 * w0 + w1 * w1 + w2 * w2
        squared += d0 * d0 + d1 * d1 + d2 * d2
        for corner in (a, b, c):
            normals[corner, 0] += n0
            normals[corner, 1] += n1
            normals[corner, 2] += n2
    for i in range(p.shape[0]):
        length = np.sqrt(normals[i, 0] ** 2 + normals[i, 1] ** 2 + normals[i, 2] ** 2)
        if length > 0.0:
            normals[i, 0] /= length
            normals[i, 1] /= length
            normals[i, 2] /= length
    mean_squared = squared / (3.0 * f.shape[0]) if f.shape[0] > 0 else 0.0
    return normals, 0.5 * area2, mean_squared


def unit_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The mesh checked, centred and scaled to a unit root-mean-square radius.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int; ``m = 0`` is allowed

    Returns
    -------
    p : (n, 3) float64
        Centred on the vertices' mean and divided by their RMS distance from it (a
        rotation-invariant scale, unlike a bounding box), so results are unitless and
        ``E|p|² - |E p|²`` loses no digits to a far-away origin.
    f : (m, 3) int64
    radius : float
        The RMS radius divided by (0 for no vertices or a single point).

    Raises
    ------
    ValueError
        For arrays of the wrong shape or type, non-finite vertices or out-of-range indices.
    """
    v = checked_vertices(vertices)
    f = checked_faces(faces, len(v), allow_empty=True)
    centred = v - v.mean(axis=0) if len(v) else v
    radius = float(np.sqrt(np.einsum("ij,ij->i", centred, centred).mean())) if len(v) else 0.0
    p = centred / radius if radius > 0 else centred
    return p, f, radius
