"""A printable solid from a relief surface: the scanned face closed by side walls and a flat
back (seed 000 §5.1, "process the translational motifs into watertight 3D meshes").

The paper simplified the motif to ~5,000 faces so that Booleans could join it to a back and
side faces, then laid the full-resolution surface back on. Here the full-resolution surface
is kept as it is and closed directly: every boundary edge gets a wall straight back along
the facing direction to a flat back ``thickness`` behind the deepest point, and where the
surface was cut by a plane (a motif's two cutting planes) the wall is that plane, filled as
one polygon. Nothing is resampled, so the front of the print is the scan, triangle for
triangle; the kernel (manifold3d) then checks the closed mesh.

The output is in the print frame (see ``solid.py``): X along the axis from the first cutting
plane, Y up the face, Z out of the wall with the back on Z = 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import mapbox_earcut
import numpy as np
import trimesh

from workers.geometry.fabrication.solid import Solid, Unprintable, from_manifold, to_manifold

__all__ = ["clip_between", "facing_direction", "print_frame", "relief_solid"]

#: A vertex this close to a cutting plane (relative to the coordinates' size) lies on it:
#: far above float32 rounding (6e-8), far below a scan's resolution.
_ON_PLANE_RELATIVE = 1e-6


def facing_direction(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The way the relief faces: its area-weighted mean normal, made perpendicular to
    ``axis``. For a cornice this is about the bisector of wall and ceiling, the direction
    from which the profile is closest to a height field, so walls straight back cross
    nothing.

    Parameters
    ----------
    vertices : (n, 3) float
        The relief surface's vertices.
    faces : (m, 3) int
        Its triangles, wound consistently.
    axis : (3,) float
        The run direction, of unit length (its component is removed as ``axis (n . axis)``).

    Returns
    -------
    (3,) float64
        The unit facing direction, perpendicular to ``axis``.

    Raises
    ------
    Unprintable
        If the summed normal has no component across ``axis`` (or is not finite).

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the motif joined "to back and side faces of the printable watertight 3D mesh"; the
       facing direction is where that back goes (the choice of direction is this module's).
    """
    normals = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    ).sum(axis=0)
    out = normals - axis * (normals @ axis)
    length = float(np.linalg.norm(out))
    if length == 0.0 or not np.isfinite(length):
        raise Unprintable("the surface has no facing direction (it is flat along its axis)")
    return out / length


def print_frame(axis: np.ndarray, out: np.ndarray) -> np.ndarray:
    """(3, 3) rows X, Y, Z of the print frame: X = axis, Z = out, Y = Z x X (up the face).

    Parameters
    ----------
    axis : (3,) float
        The run direction (normalised here).
    out : (3,) float
        The facing direction; its part along ``axis`` is removed before normalising.

    Returns
    -------
    (3, 3) float64
        Orthonormal rows X, Y, Z, a right-handed frame.

    References
    ----------
    .. [1] None (a convention): the print frame of :mod:`workers.geometry.fabrication.solid`.
    """
    x = axis / np.linalg.norm(axis)
    z = out - x * (out @ x)
    z = z / np.linalg.norm(z)
    return np.array([x, np.cross(z, x), z])


def _clean_surface(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.Trimesh(vertices, faces, process=True)  # merges coincident vertices
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) == 0:
        raise Unprintable("the surface has no faces left to print")
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, len(mesh.faces))
    largest = np.argmax(np.bincount(labels))
    if (labels != largest).any():  # loose fragments of a scan print as debris
        mesh.update_faces(labels == largest)
        mesh.remove_unreferenced_vertices()
    if not mesh.is_winding_consistent:
        trimesh.repair.fix_winding(mesh)
        if not mesh.is_winding_consistent:
            raise Unprintable("the surface cannot be wound consistently (a Möbius-like scan?)")
    return mesh


def _boundary_loops(faces: np.ndarray) -> list[np.ndarray]:
    """Boundary loops as vertex sequences, each in the direction its faces traverse it."""
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    if (counts > 2).any():
        raise Unprintable(f"the surface has {int((counts > 2).sum())} edges shared by 3+ faces")
    edges = directed[counts[inverse.ravel()] == 1]
    following: dict[int, int] = {}
    for start, end in edges.tolist():
        if start in following:
            raise Unprintable(f"the surface's boundary is pinched at vertex {start}; repair it")
        following[start] = end
    loops, seen = [], set()
    for first in following:
        if first in seen:
            continue
        loop = [first]
        seen.add(first)
        vertex = following[first]
        while vertex != first:
            if vertex in seen or vertex not in following:
                raise Unprintable("the surface's boundary does not close into loops")
            loop.append(vertex)
            seen.add(vertex)
            vertex = following[vertex]
        loops.append(np.array(loop, dtype=np.int64))
    return loops


def _polygon_fill(ring: np.ndarray, points_2d: np.ndarray) -> np.ndarray:
    """Triangles filling the simple polygon ``ring`` (vertex indices), wound like the ring."""
    coords = np.ascontiguousarray(points_2d[ring], dtype=np.float64)
    local = mapbox_earcut.triangulate_float64(coords, np.array([len(ring)], dtype=np.uint32))
    local = local.reshape(-1, 3).astype(np.int64)
    if len(local) != len(ring) - 2:
        raise Unprintable("a side of the solid is not a simple polygon (the relief folds back)")
    a, b, c = (coords[local[:, i]] for i in range(3))
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    x, y = coords[:, 0], coords[:, 1]
    ring_area = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    flip = np.sign(area) != np.sign(ring_area)
    local[flip] = local[flip][:, ::-1]
    return ring[local]


def _runs_on_plane(loop: np.ndarray, on_plane: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) positions in ``loop`` of maximal runs of 2+ consecutive vertices on a
    cutting plane; the edges between them are the cut."""
    flags = on_plane[loop]
    if flags.all():
        raise Unprintable("the whole boundary lies on a cutting plane: nothing to close")
    shift = int(np.argmin(flags))  # start the scan on a vertex off the plane
    runs = []
    i, count = 0, len(loop)
    while i < count:
        if flags[(shift + i) % count]:
            j = i
            while j + 1 < count and flags[(shift + j + 1) % count]:
                j += 1
            if j > i:
                runs.append(((shift + i) % count, (shift + j) % count))
            i = j + 1
        else:
            i += 1
    return runs


def _close(
    points: np.ndarray,
    faces: np.ndarray,
    loop: np.ndarray,
    plane_of: np.ndarray,
    back_z: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Walls, cut caps and the flat back for the outer boundary ``loop``.

    ``plane_of[v]`` is -1 for a vertex on no cutting plane, else the plane's index (0 at
    X = 0, 1 at X = period). Each boundary vertex b gets a twin b' on the back (same X, Y).
    """
    n = len(points)
    loop_len = len(loop)
    runs = {  # loop position where a cut starts -> where it ends
        start: end for plane in (0, 1) for start, end in _runs_on_plane(loop, plane_of == plane)
    }
    inside_run = np.zeros(loop_len, dtype=bool)
    for start, end in runs.items():
        k = (start + 1) % loop_len
        while k != end:
            inside_run[k] = True
            k = (k + 1) % loop_len
    # the back twins of every loop vertex not strictly inside a cut
    keep = ~inside_run
    twin = np.full(loop_len, -1, dtype=np.int64)
    twin[keep] = n + np.arange(int(keep.sum()))
    back_points = points[loop[keep]].copy()
    back_points[:, 2] = back_z
    all_points = np.concatenate([points, back_points])

    new_faces = []
    cut_edge = np.zeros(loop_len, dtype=bool)  # edge k -> k+1 lies in a cut
    for start, end in runs.items():
        k = start
        while k != end:
            cut_edge[k] = True
            k = (k + 1) % loop_len
        positions: list[int] = []
        k = int(end)
        while True:  # b_end ... b_start, then the twins of b_start and b_end
            positions.append(k)
            if k == start:
                break
            k = int((k - 1) % loop_len)
        ring = np.concatenate([loop[positions], [twin[start], twin[end]]])
        new_faces.append(_polygon_fill(ring, all_points[:, 1:]))  # in the plane: (Y, Z)
    for k in np.flatnonzero(~cut_edge).tolist():
        nxt = (k + 1) % loop_len
        p, q = loop[k], loop[nxt]
        new_faces.append(np.array([[q, p, twin[k]], [q, twin[k], twin[nxt]]]))
    # the back: the twins in loop order, reversed (every wall and cap runs them forwards)
    ring = twin[keep][::-1]
    new_faces.append(_polygon_fill(ring, all_points[:, :2]))
    return all_points, np.concatenate([faces, *new_faces])


def _fill_holes(
    points: np.ndarray, faces: np.ndarray, holes: Sequence[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """Small scan holes, patched: ear-cut in the hole's own best-fit plane, or where the hole
    does not project to a simple polygon there, a fan from its centroid."""
    patches = [faces]
    extra: list[np.ndarray] = []
    for loop in holes:
        corners = points[loop]
        centre = corners.mean(axis=0)
        plane = np.linalg.svd(corners - centre, full_matrices=False)[2][:2]
        flat = np.zeros((len(points), 2))
        flat[loop] = (corners - centre) @ plane.T
        try:
            patches.append(_polygon_fill(loop[::-1], flat))
        except Unprintable:
            middle = len(points) + len(extra)
            extra.append(centre)
            patches.append(np.column_stack([np.roll(loop, -1), loop, np.full(len(loop), middle)]))
    if extra:
        points = np.concatenate([points, np.array(extra)])
    return points, np.concatenate(patches)


def _loop_area(points_2d: np.ndarray, loop: np.ndarray) -> float:
    x, y = points_2d[loop, 0], points_2d[loop, 1]
    return float(abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) / 2)


def clip_between(
    vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, between: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """The surface between two planes across the unit ``axis`` at ``between`` (positions
    ``vertices @ axis``), triangles cut at each plane.

    Raises
    ------
    ValueError
        If ``between`` is not two increasing finite positions.
    Unprintable
        If nothing of the surface lies between the planes.
    """
    start, end = float(between[0]), float(between[1])
    if not (np.isfinite(start) and np.isfinite(end) and end > start):
        raise ValueError(f"between must be two increasing positions, not {between}")
    from trimesh.intersections import slice_faces_plane

    # a motif read back from a float32 PLY lies on its planes only to float32 rounding:
    # put such vertices on the plane exactly, or the clip leaves slivers beside them
    snap = _ON_PLANE_RELATIVE * float(np.abs(vertices).max() + np.ptp(vertices, axis=0).max())
    positions = vertices @ axis
    vertices = vertices.copy()
    for position in (start, end):
        near = np.abs(positions - position) <= snap
        vertices[near] += np.outer(position - positions[near], axis)
    vertices, faces = slice_faces_plane(
        vertices, faces, plane_normal=axis, plane_origin=axis * start
    )[:2]
    if len(faces):
        vertices, faces = slice_faces_plane(
            vertices, faces, plane_normal=-axis, plane_origin=axis * end
        )[:2]
    if len(faces) == 0:
        raise Unprintable("the surface has nothing between the two cutting planes")
    return np.asarray(vertices, dtype=np.float64), np.asarray(faces, dtype=np.int64)


def relief_solid(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    axis: Sequence[float] | np.ndarray,
    out: Sequence[float] | np.ndarray | None = None,
    between: tuple[float, float] | None = None,
    thickness_mm: float = 5.0,
    mm_per_unit: float = 1.0,
    name: str = "motif",
) -> Solid:
    """Close a relief surface into a printable solid.

    Parameters
    ----------
    vertices : (n, 3) float
        The open relief surface (a motif cut by the segmentation, or any relief scan), in scan
        units and any pose.
    faces : (m, 3) int
    axis : (3,) float
        The moulding's run direction (the motif's translation); the print frame's X.
    out : (3,) float, optional
        The direction the relief faces; default :func:`facing_direction`.
    between : (start, end), optional
        Positions along ``axis`` (``vertices @ axis``, scan units) of two cutting planes; the
        surface is clipped to them and its ends become flat walls, so copies of the solid
        translated by ``end - start`` meet face to face.
    thickness_mm : float, default 5.0
        The flat back lies this far behind the deepest point of the relief.
    mm_per_unit : float, default 1.0
        Scan units to millimetres.
    name : str, default "motif"
        The solid's name.

    Returns
    -------
    Solid
        In mm, in the print frame; ``info`` holds the frame (``frame``, rows X, Y, Z in scan
        coordinates), ``origin`` (scan point at the print frame's origin), ``period_mm``
        (``end - start`` in mm when given, else None), ``mm_per_unit``, ``thickness_mm``,
        ``relief_depth_mm``, ``holes_filled`` and ``surface_faces`` (faces of the cleaned
        surface before holes were filled).

    Raises
    ------
    ValueError
        For malformed arrays or parameters.
    Unprintable
        When the surface cannot be closed this way (no boundary, folds over its own back, an
        empty clip), with the reason.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the translational motifs processed "into watertight 3D meshes which could be
       fabricated" by joining them to back and side faces. Departure: no simplification to
       ~5,000 faces and re-laid surface; the full-resolution surface is closed directly.
    .. [2] Mapbox earcut (mapbox_earcut): the ear-clipping triangulation of the cut caps,
       the flat back and the filled holes.
    .. [3] Manifold (E. Lalish et al., the manifold3d library): the check of the closed
       mesh.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) < 3:
        raise ValueError(f"vertices must be (n >= 3, 3), not {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ValueError(f"faces must be (m >= 1, 3), not {faces.shape}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError("a face refers to a vertex that does not exist")
    if not np.isfinite(vertices).all():
        raise ValueError("vertices must be finite")
    if not (np.isfinite(thickness_mm) and thickness_mm > 0):
        raise ValueError(f"thickness_mm must be positive, not {thickness_mm}")
    if not (np.isfinite(mm_per_unit) and mm_per_unit > 0):
        raise ValueError(f"mm_per_unit must be positive, not {mm_per_unit}")
    axis_vector = np.asarray(axis, dtype=np.float64)
    if axis_vector.shape != (3,) or not np.isfinite(axis_vector).all():
        raise ValueError("axis must be a finite (3,) vector")
    if np.linalg.norm(axis_vector) == 0:
        raise ValueError("axis must not be zero")
    axis_vector = axis_vector / np.linalg.norm(axis_vector)

    if between is not None:
        start, end = float(between[0]), float(between[1])
        vertices, faces = clip_between(vertices, faces, axis_vector, (start, end))
    mesh = _clean_surface(vertices, faces)
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)
    out_vector = (
        facing_direction(vertices, faces, axis_vector)
        if out is None
        else np.asarray(out, dtype=np.float64)
    )
    frame = print_frame(axis_vector, out_vector)
    origin_x = start if between is not None else float((vertices @ frame[0]).min())
    local = vertices @ frame.T
    local[:, 0] -= origin_x
    local *= mm_per_unit
    # the relief must face +Z: flip a surface wound the other way
    if (
        np.cross(local[faces[:, 1]] - local[faces[:, 0]], local[faces[:, 2]] - local[faces[:, 0]])[
            :, 2
        ].sum()
        < 0
    ):
        faces = faces[:, ::-1].copy()

    plane_of = np.full(len(local), -1, dtype=np.int64)
    period_mm = None
    if between is not None:
        period_mm = (end - start) * mm_per_unit
        tolerance = _ON_PLANE_RELATIVE * float(np.abs(local).max() + np.ptp(local, axis=0).max())
        for plane, position in ((0, 0.0), (1, period_mm)):
            on = np.abs(local[:, 0] - position) <= tolerance
            local[on, 0] = position  # exactly planar ends, so copies meet face to face
            plane_of[on] = plane
    loops = _boundary_loops(faces)
    if not loops:
        raise Unprintable("the surface is already closed: upload it as a solid instead")
    areas = [_loop_area(local[:, :2], loop) for loop in loops]
    outer = int(np.argmax(areas))
    holes = [loop for i, loop in enumerate(loops) if i != outer]
    surface_faces = len(faces)
    local, faces = _fill_holes(local, faces, holes)
    plane_of = np.concatenate([plane_of, np.full(len(local) - len(plane_of), -1)])

    depth_low, depth_high = float(local[:, 2].min()), float(local[:, 2].max())
    back_z = depth_low - thickness_mm
    points, closed = _close(local, faces, loops[outer], plane_of, back_z)
    points[:, 2] -= back_z
    lowest_y = float(points[:, 1].min())
    points[:, 1] -= lowest_y
    origin = frame.T @ np.array([origin_x, lowest_y / mm_per_unit, back_z / mm_per_unit])
    info: dict[str, Any] = {
        "frame": frame.tolist(),
        "origin": origin.tolist(),
        "mm_per_unit": mm_per_unit,
        "thickness_mm": thickness_mm,
        "relief_depth_mm": depth_high - depth_low,
        "holes_filled": len(holes),
        "surface_faces": surface_faces,
        "period_mm": period_mm,
    }
    try:  # through the kernel: it checks the closed mesh and collapses zero-area slivers
        kernel = to_manifold(Solid(points, closed, name))
    except ValueError as exc:
        raise Unprintable(f"the closed relief is not a valid solid: {exc}") from exc
    return from_manifold(kernel, name, info)
