"""The one check of a triangle mesh handed to an algorithm: shapes, types, finite
coordinates, face indices in range, with one wording of every refusal.

Every pure geometry entry point (saliency, simplification, descriptors, enhancement,
segmentation) calls :func:`checked_mesh` first, so the same bad array is refused the same
way whichever job meets it, and each algorithm receives contiguous float64 vertices and
int64 faces.
"""

from __future__ import annotations

import numpy as np

__all__ = ["checked_faces", "checked_mesh", "checked_vertices", "degenerate_surface"]


def checked_vertices(
    vertices: object, name: str = "vertices", *, allow_empty: bool = True
) -> np.ndarray:
    """``vertices`` as a contiguous (n, 3) float64 array.

    Parameters
    ----------
    vertices : (n, 3) float or int, array_like
        Vertex positions; integer coordinates are accepted and converted.
    name : str, default "vertices"
        What the array is called in the error messages (e.g. ``"simplified_vertices"``).
    allow_empty : bool, default True
        Whether ``n = 0`` is accepted.

    Returns
    -------
    (n, 3) float64
        C-contiguous; the input itself when it already is such an array, else a copy.

    Raises
    ------
    ValueError
        For another shape, a non-numeric dtype, NaN or infinite coordinates, or (with
        ``allow_empty=False``) no vertices.

    References
    ----------
    .. [1] None (an argument check, no paper); the face-vertex ("indexed triangle set")
       layout of the PLY, OFF and glTF 2.0 formats the loaders read, 0-based indices.
    """
    array = np.asarray(vertices)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), not {array.shape}")
    if not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise ValueError(f"{name} must be numeric, not {array.dtype}")
    if not allow_empty and len(array) == 0:
        what = "it" if name == "vertices" else name
        raise ValueError(f"the mesh is empty: {what} has no vertices")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} contain NaN or infinite coordinates (they must be finite)")
    return array


def checked_faces(faces: object, vertex_count: int, *, allow_empty: bool = False) -> np.ndarray:
    """``faces`` as a contiguous (m, 3) int64 array of indices into ``vertex_count``
    vertices.

    Parameters
    ----------
    faces : (m, 3) int, array_like
        Triangles as 0-based vertex indices. An empty ``(0, 3)`` array of any dtype passes
        the type check (only non-empty arrays must be integer).
    vertex_count : int
        ``n``, the number of vertices the indices refer to.
    allow_empty : bool, default False
        Whether ``m = 0`` is accepted.

    Returns
    -------
    (m, 3) int64
        C-contiguous; the input itself when it already is such an array, else a copy.

    Raises
    ------
    ValueError
        For another shape, non-integer indices, an index outside ``[0, vertex_count)``, or
        (unless ``allow_empty``) no faces.

    References
    ----------
    .. [1] None (an argument check, no paper); the face-vertex ("indexed triangle set")
       layout of the PLY, OFF and glTF 2.0 formats the loaders read, 0-based indices.
    """
    array = np.asarray(faces)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), not {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"faces must be integer vertex indices, not {array.dtype}")
    if not allow_empty and len(array) == 0:
        raise ValueError("the mesh is empty: it has no faces")
    array = np.ascontiguousarray(array, dtype=np.int64)
    if array.size and (array.min() < 0 or array.max() >= vertex_count):
        raise ValueError(
            f"face indices must lie in [0, {vertex_count}), the vertex count; "
            f"found {array.min()} .. {array.max()}"
        )
    return array


def checked_mesh(
    vertices: object, faces: object, *, allow_no_faces: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) float64 vertices and (m, 3) int64 faces, checked as
    :func:`checked_vertices` and :func:`checked_faces` do; a mesh needs at least one vertex,
    and at least one face unless ``allow_no_faces`` (a point cloud).

    Parameters
    ----------
    vertices : (n, 3) float or int, array_like
        Vertex positions, finite; ``n >= 1``.
    faces : (m, 3) int, array_like
        Triangles as indices in ``[0, n)``; ``m >= 1`` unless ``allow_no_faces``.
    allow_no_faces : bool, default False
        Accept ``m = 0`` (a point cloud).

    Returns
    -------
    vertices : (n, 3) float64
        C-contiguous.
    faces : (m, 3) int64
        C-contiguous.

    Raises
    ------
    ValueError
        As :func:`checked_vertices` and :func:`checked_faces`, worded the same way.

    References
    ----------
    .. [1] None (an argument check, no paper); the face-vertex ("indexed triangle set")
       layout of the PLY, OFF and glTF 2.0 formats the loaders read, 0-based indices.
    """
    v = checked_vertices(vertices, allow_empty=False)
    return v, checked_faces(faces, len(v), allow_empty=allow_no_faces)


def degenerate_surface(vertices: np.ndarray, faces: np.ndarray, surface_area: float) -> str | None:
    """Why a mesh with faces has no surface to work on, or None when it has one: every
    vertex one point, every vertex on one line, or every triangle of zero area (a CAD export
    of construction lines, a scan that collapsed). Ingest rejects such a file with this."""
    if len(faces) == 0:
        return None
    points = np.asarray(vertices, dtype=np.float64)
    extent = float(np.ptp(points, axis=0).max()) if len(points) else 0.0
    # relative to the mesh's own size: a surface of 1e-12 of its bounding square is none
    if surface_area > 1e-12 * max(extent, 1e-300) ** 2:
        return None
    if extent == 0.0:
        return f"all {len(points):,} vertices are one point: there is no surface"
    sample = points[:: max(1, len(points) // 20_000)] - points.mean(axis=0)
    singular = np.linalg.svd(sample, compute_uv=False)
    if singular[1] <= 1e-9 * singular[0]:
        return f"all {len(points):,} vertices lie on one line: there is no surface"
    return f"all {len(faces):,} triangles have zero area: there is no surface"
