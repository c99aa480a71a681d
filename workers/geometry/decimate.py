"""The working mesh the analysis runs on: duplicate corners welded, huge scans clustered first.

Two problems with taking a file's vertex list as it is:

- **STL and many exporters store every triangle's corners separately** (a "triangle soup":
  3 vertices per face). On a soup no two faces share an edge, so the quadric simplification
  cannot collapse across faces and the saliency sees only isolated triangles. Bitwise-equal
  positions are therefore merged first (:func:`weld_exact`).
- **A 10 M-triangle scan does not fit the analysis in a few GiB**: quadric simplification of
  10 M faces peaked at 4.9 GiB on its own, rendering them at 11 GiB (``bench/bench_large_scan.py``).
  Above a face budget the mesh is first reduced by vertex clustering on a uniform grid
  (:func:`cluster_decimate`; Rossignac & Borrel 1993), which costs a sort of one integer key
  per vertex and welds the soup at the same time; the quadric simplification then starts from
  that.

Both return ``inverse``, the working vertex of every original vertex, so per-vertex results
(the saliency) are carried back to the file's vertices by indexing.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["WorkingMesh", "cluster_decimate", "weld_exact", "working_mesh"]


class WorkingMesh(NamedTuple):
    """A mesh derived from the file's, and the way back to the file's vertices.

    vertices : (k, 3) float64; faces : (m', 3) int64; inverse : (n,) int64, the working
    vertex of each original vertex; method : ``"welded"`` or ``"clustered"``; cell : the
    clustering grid's cell size (0 when welded).
    """

    vertices: np.ndarray
    faces: np.ndarray
    inverse: np.ndarray
    method: str
    cell: float


def _clean_faces(faces: np.ndarray) -> np.ndarray:
    """Drop faces that lost a corner (two corners merged) and repeated faces."""
    a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
    keep = (a != b) & (b != c) & (a != c)
    faces = faces[keep]
    if len(faces) == 0:
        return faces.reshape(0, 3)
    ordered = np.sort(faces, axis=1)
    _, first = np.unique(ordered, axis=0, return_index=True)
    return faces[np.sort(first)]


def weld_exact(vertices: np.ndarray, faces: np.ndarray) -> WorkingMesh:
    """Merge vertices whose three coordinates are bitwise equal.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int

    Returns
    -------
    WorkingMesh
        The distinct positions in order of first appearance, faces reindexed (faces that
        lose a corner and repeated faces dropped), and ``inverse``.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(v) == 0:
        return WorkingMesh(v.reshape(0, 3), f.reshape(0, 3), np.zeros(0, np.int64), "welded", 0.0)
    order = np.lexsort((v[:, 2], v[:, 1], v[:, 0]))
    ordered = v[order]
    starts = np.ones(len(v), dtype=bool)
    starts[1:] = (ordered[1:] != ordered[:-1]).any(axis=1)
    group = np.cumsum(starts) - 1  # group of each sorted vertex
    # number groups by first appearance in the file, so a mesh without duplicates is unchanged
    first = np.full(int(group[-1]) + 1, len(v), dtype=np.int64)
    np.minimum.at(first, group, order)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    inverse = np.empty(len(v), dtype=np.int64)
    inverse[order] = rank[group]
    welded = v[np.sort(first)]
    return WorkingMesh(welded, _clean_faces(inverse[f]), inverse, "welded", 0.0)


def cluster_decimate(vertices: np.ndarray, faces: np.ndarray, target_faces: int) -> WorkingMesh:
    """Vertex clustering on a uniform grid to about ``target_faces`` faces.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    target_faces : int
        The cell size is chosen so a surface of the mesh's area gets about this many faces
        (two per occupied cell); the result may be somewhat larger or smaller.

    Returns
    -------
    WorkingMesh
        One vertex per occupied cell at the mean of its vertices, faces reindexed (faces
        that collapse dropped), ``inverse`` and the cell size.

    References
    ----------
    .. [1] J. Rossignac and P. Borrel, "Multi-resolution 3D approximations for rendering
       complex scenes", Modeling in Computer Graphics, 1993.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if target_faces < 2:
        raise ValueError(f"target_faces must be at least 2, not {target_faces}")
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * float(np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    del a, b, c
    lower = v.min(axis=0)
    extent = float(np.ptp(v, axis=0).max())
    # a regular grid of side h holds 2 faces per cell on the surface: area / h² cells
    cell = max(np.sqrt(2.0 * area / target_faces), extent / 2.0**20, 1e-300)
    keys = np.floor((v - lower) / cell).astype(np.int64)
    packed = (keys[:, 0] << 42) | (keys[:, 1] << 21) | keys[:, 2]
    del keys
    _, inverse = np.unique(packed, return_inverse=True)
    inverse = inverse.ravel().astype(np.int64)
    del packed
    count = np.bincount(inverse)
    centres = np.stack(
        [np.bincount(inverse, weights=v[:, axis]) / count for axis in range(3)], axis=1
    )
    return WorkingMesh(centres, _clean_faces(inverse[f]), inverse, "clustered", float(cell))


def working_mesh(vertices: np.ndarray, faces: np.ndarray, *, max_faces: int) -> WorkingMesh:
    """:func:`weld_exact` up to ``max_faces`` faces, else :func:`cluster_decimate` to it."""
    if len(faces) > max_faces:
        return cluster_decimate(vertices, faces, max_faces)
    return weld_exact(vertices, faces)
