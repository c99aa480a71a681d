"""Closing what :func:`~workers.geometry.fabrication.relief.relief_solid` cannot close as it is
(issue 18), so that a default order prints instead of failing:

* :func:`capped_slab`: a motif cut from a **closed** solid (a CAD model, a scanned cast) is a
  slab whose whole boundary lies on the two cutting planes. Each plane's loops are
  triangulated (manifold3d's polygon triangulation, holes included) and the slab is closed
  exactly, with no back added: the model already has one.
* :func:`heightfield_solid`: a scan whose surface crosses itself (noise, paint layers, a
  fold) or folds back over its own back from the facing direction cannot be closed with walls
  straight back. Its front is resampled as a height field seen from the facing direction (the
  first surface a ray from the front meets, on a grid of about the scan's own edge length),
  then closed with straight walls and a flat back. Such a solid cannot cross itself. What it
  loses is what lies under an overhang as seen from the front: undercuts print filled.

Both return solids in the print frame of :mod:`~workers.geometry.fabrication.relief` (X along
the axis from the first cutting plane, Z out of the relief, resting at Z = 0), with ``info``
saying how the front was made (``front``) and why.
"""

from __future__ import annotations

from typing import Any

import manifold3d
import numpy as np
import trimesh
from scipy import ndimage

from workers.geometry.fabrication.relief import (
    _boundary_loops,
    clip_between,
    facing_direction,
    print_frame,
)
from workers.geometry.fabrication.solid import Solid, Unprintable, from_manifold, to_manifold

__all__ = ["MAX_HEIGHTFIELD_CELLS", "capped_slab", "front_direction", "heightfield_solid"]

#: The height field's grid is coarsened until it has at most this many cells (2 triangles
#: each): a bound on memory and time whatever the scan's resolution.
MAX_HEIGHTFIELD_CELLS = 1_500_000
#: Cells are the scan's median edge length, within these bounds (mm).
_CELL_MM = (0.1, 2.0)
#: Grid rows (across the axis) at either long edge where fewer than this share of the rays
#: meet the surface are ragged scan edges, left out.
_ROW_COVERAGE = 0.5
_ON_PLANE_RELATIVE = 1e-6
#: Normals summing (across the axis) to less than this share of the area cancel: the surface
#: wraps round (a closed model's slab) and its mean normal points nowhere in particular.
_CANCELLING = 0.01


def front_direction(vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The facing direction of :func:`facing_direction`; for a surface whose normals cancel
    (across the axis they sum to under 1 % of its area: a slab of a closed solid), the main
    normal direction across the axis, turned to the side whose faces spread further along
    it (a relief's front is not flat, a back is)."""
    cross = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]],
                     vertices[faces[:, 2]] - vertices[faces[:, 0]])  # fmt: skip
    area = np.linalg.norm(cross, axis=1)
    used = area > 0
    if not used.any():
        raise Unprintable("the surface has no area")
    summed = cross.sum(axis=0)
    if np.linalg.norm(summed - axis * (summed @ axis)) > _CANCELLING * area.sum():
        return facing_direction(vertices, faces, axis)
    normals = cross[used] / area[used, None]
    across = normals - np.outer(normals @ axis, axis)
    direction = np.linalg.eigh((across * area[used, None]).T @ across)[1][:, -1]
    centroid = vertices[faces[used]].mean(axis=1) @ direction

    def spread(side: np.ndarray) -> float:
        if not side.any():
            return 0.0
        weights = area[used][side]
        mean = np.average(centroid[side], weights=weights)
        return float(np.average((centroid[side] - mean) ** 2, weights=weights))

    facing = normals @ direction
    return direction if spread(facing > 0.5) >= spread(facing < -0.5) else -direction


def _to_frame(
    vertices: np.ndarray, axis: np.ndarray, out: np.ndarray, start: float, mm_per_unit: float
) -> tuple[np.ndarray, np.ndarray]:
    frame = print_frame(axis, out)
    local = vertices @ frame.T
    local[:, 0] -= start
    return local * mm_per_unit, frame


def _finish(
    points: np.ndarray, faces: np.ndarray, frame: np.ndarray, start: float, mm_per_unit: float,
    name: str, info: dict[str, Any],
) -> Solid:  # fmt: skip
    """Rest the solid on Z = 0 and Y = 0, record the frame, and pass it through the kernel."""
    low_y, low_z = float(points[:, 1].min()), float(points[:, 2].min())
    points = points - np.array([0.0, low_y, low_z])
    origin = frame.T @ np.array([start, low_y / mm_per_unit, low_z / mm_per_unit])
    info = {"frame": frame.tolist(), "origin": origin.tolist(), "mm_per_unit": mm_per_unit} | info
    try:
        kernel = to_manifold(Solid(points, faces, name))
    except ValueError as exc:
        raise Unprintable(f"the rebuilt solid is not valid: {exc}") from exc
    return from_manifold(kernel, name, info)


def _open_between(
    vertices: np.ndarray, faces: np.ndarray, axis: np.ndarray, start: float, end: float
) -> bool:
    """Whether the surface has a boundary strictly between the two planes: the cheap test
    that turns an open scan away before the clip and clean-up a closed slab needs (0.2 s on
    a 100,000-face motif). Coincident vertices are merged first, as the clean-up would."""
    rows = np.ascontiguousarray(vertices, dtype=np.float64)
    # a row's 24 bytes as one key: np.unique(axis=0) sorts column by column, 10x slower
    _, first, merged = np.unique(
        rows.view(np.dtype((np.void, 24))).ravel(), return_index=True, return_inverse=True
    )
    points = rows[first]
    f = merged.reshape(-1)[faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges = edges[edges[:, 0] != edges[:, 1]]
    keys, counts = np.unique(edges[:, 0] * len(points) + edges[:, 1], return_counts=True)
    once = keys[counts == 1]
    rims = np.unique(np.concatenate([once // len(points), once % len(points)]))
    if len(rims) == 0:
        return False
    position = points[rims] @ axis
    tolerance = _ON_PLANE_RELATIVE * float(np.abs(vertices).max() + np.ptp(vertices, axis=0).max())
    return bool(((position > start + 10 * tolerance) & (position < end - 10 * tolerance)).any())


def capped_slab(
    vertices: np.ndarray, faces: np.ndarray, *, axis: np.ndarray, between: tuple[float, float],
    mm_per_unit: float = 1.0, name: str = "motif",
) -> Solid | None:  # fmt: skip
    """The slab of a closed solid between the cutting planes, closed by capping each plane's
    boundary loops; None when the surface is not such a slab (some boundary lies off the
    planes, or the boundary does not form simple loops).

    Raises
    ------
    Unprintable
        When it is such a slab but the caps do not close it into a valid solid.
    """
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    start, end = float(between[0]), float(between[1])
    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if _open_between(v, f, axis, start, end):
        return None  # a scan's open edge runs between the planes: not a closed model's slab
    v, f = clip_between(v, f, axis, (start, end))
    mesh = trimesh.Trimesh(v, f, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)
    try:
        loops = _boundary_loops(f)
    except Unprintable:
        return None
    if not loops:
        return None
    tolerance = _ON_PLANE_RELATIVE * float(np.abs(v).max() + np.ptp(v, axis=0).max()) * 10
    position = v @ axis
    on_start = np.abs(position - start) <= tolerance
    on_end = np.abs(position - end) <= tolerance
    if not all((on_start[loop].all() or on_end[loop].all()) for loop in loops):
        return None
    out = front_direction(v, f, axis)
    frame = print_frame(axis, out)
    u, w = frame[1], frame[2]
    caps = []
    for on in (on_start, on_end):
        rings = [loop for loop in loops if on[loop].all()]
        if not rings:
            continue
        planar = [np.column_stack([v[r] @ u, v[r] @ w]) for r in rings]
        areas = [_signed_area(p) for p in planar]
        # the surface runs along each ring; the cap must run the other way round it. The
        # triangulation fills counter-clockwise outer rings (clockwise holes) and winds its
        # triangles counter-clockwise: turn the rings so the outer one is counter-clockwise,
        # and the triangles back when that was the surface's own way round
        surface_ccw = areas[int(np.argmax(np.abs(areas)))] > 0
        if not surface_ccw:
            rings, planar = [r[::-1] for r in rings], [q[::-1] for q in planar]
        ids = np.concatenate(rings)
        triangles = ids[np.asarray(manifold3d.triangulate(planar), dtype=np.int64)]
        caps.append(triangles[:, ::-1] if surface_ccw else triangles)
    closed = np.vstack([f, *caps])
    local, frame = _to_frame(v, axis, out, start, mm_per_unit)
    period_mm = (end - start) * mm_per_unit
    local[on_start, 0], local[on_end, 0] = 0.0, period_mm  # exactly planar ends
    if trimesh.Trimesh(local, closed, process=False).volume < 0:
        closed = closed[:, ::-1]
    depth = float(np.ptp(local[:, 2]))
    info = {
        "period_mm": period_mm, "thickness_mm": None, "relief_depth_mm": depth,
        "holes_filled": 0, "surface_faces": len(f),
        "front": "a closed solid's slab, capped at the cutting planes",
    }  # fmt: skip
    return _finish(local, closed, frame, start, mm_per_unit, name, info)


def _signed_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _grid_faces(nx: int, ny: int) -> np.ndarray:
    index = np.arange(nx * ny).reshape(ny, nx)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def _perimeter(nx: int, ny: int) -> np.ndarray:
    """Grid indices around the border, counter-clockwise seen from +Z."""
    index = np.arange(nx * ny).reshape(ny, nx)
    return np.concatenate([index[0, :], index[1:, -1], index[-1, -2::-1], index[-2:0:-1, 0]])


def heightfield_solid(
    vertices: np.ndarray, faces: np.ndarray, *, axis: np.ndarray,
    between: tuple[float, float] | None, thickness_mm: float = 5.0, mm_per_unit: float = 1.0,
    name: str = "motif", cell_mm: float | None = None, reason: str = "",
) -> Solid:  # fmt: skip
    """The relief's front as a height field, closed with straight walls and a flat back
    ``thickness_mm`` behind its deepest point.

    The grid runs from the first cutting plane to the second exactly (or over the surface's
    extent along the axis), so copies translated by the period still meet face to face; its
    cells are ``cell_mm`` (default: the surface's median edge, 0.1–2 mm, coarsened to at most
    :data:`MAX_HEIGHTFIELD_CELLS`). Rays that miss the surface inside it (holes) take the
    nearest hit's height; ragged rows at the long edges are left out.

    Raises
    ------
    Unprintable
        If no ray meets the surface, or nothing lies between the planes.
    """
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    v, f = np.asarray(vertices, np.float64), np.asarray(faces, np.int64)
    if between is not None:
        v, f = clip_between(v, f, axis, between)
    mesh = trimesh.Trimesh(v, f, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    v, f = np.asarray(mesh.vertices), np.asarray(mesh.faces, dtype=np.int64)
    if len(f) == 0:
        raise Unprintable("the surface has no faces left to print")
    out = front_direction(v, f, axis)
    start = float(between[0]) if between is not None else float((v @ axis).min())
    local, frame = _to_frame(v, axis, out, start, mm_per_unit)
    if between is not None:
        length = (between[1] - between[0]) * mm_per_unit
    else:
        length = float(local[:, 0].max())
    low_y, high_y = float(local[:, 1].min()), float(local[:, 1].max())
    if cell_mm is None:
        edges = np.linalg.norm(local[f[:, 0]] - local[f[:, 1]], axis=1)
        cell_mm = float(np.clip(np.median(edges), *_CELL_MM))
    cells = (length / cell_mm + 1) * ((high_y - low_y) / cell_mm + 1)
    if cells > MAX_HEIGHTFIELD_CELLS:
        cell_mm *= float(np.sqrt(cells / MAX_HEIGHTFIELD_CELLS))
    nx = max(2, int(np.ceil(length / cell_mm)) + 1)
    ny = max(2, int(np.ceil((high_y - low_y) / cell_mm)) + 1)
    xs, ys = np.linspace(0.0, length, nx), np.linspace(low_y, high_y, ny)
    # rays just inside the end planes and the long edges (not along a boundary edge)
    inset = 1e-3 * cell_mm
    ray_x = np.clip(xs, inset, length - inset)
    ray_y = np.clip(ys, low_y + inset, high_y - inset)
    gx, gy = np.meshgrid(ray_x, ray_y)
    top = float(local[:, 2].max()) + 1.0
    origins = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, top)])
    directions = np.tile([0.0, 0.0, -1.0], (len(origins), 1))
    front = trimesh.Trimesh(local, f, process=False)
    hits, which, _ = front.ray.intersects_location(origins, directions, multiple_hits=False)
    first = np.full(len(origins), np.nan)
    first[which] = hits[:, 2]
    height = first.reshape(ny, nx)
    seen = np.isfinite(height)
    if not seen.any():
        raise Unprintable("no part of the surface faces the front: nothing to print")
    coverage = seen.mean(axis=1)
    rows = np.flatnonzero(coverage >= _ROW_COVERAGE)
    if len(rows) < 2:
        raise Unprintable("the surface is too ragged across its width to be printed")
    keep = slice(int(rows[0]), int(rows[-1]) + 1)
    height, seen, ys = height[keep], seen[keep], ys[keep]
    ny = len(ys)
    if not seen.all():  # holes: the nearest hit's height
        nearest = ndimage.distance_transform_edt(~seen, return_distances=False, return_indices=True)
        height = height[nearest[0], nearest[1]]
    back = float(height.min()) - thickness_mm
    gx, gy = np.meshgrid(xs, ys)
    top_points = np.column_stack([gx.ravel(), gy.ravel(), height.ravel()])
    ring = _perimeter(nx, ny)
    bottom = top_points[ring].copy()
    bottom[:, 2] = back
    centre = np.array([[0.5 * length, 0.5 * (ys[0] + ys[-1]), back]])
    n_top, n_ring = len(top_points), len(ring)
    b = n_top + np.arange(n_ring)
    c = n_top + n_ring
    t, t_next = ring, np.roll(ring, -1)
    b_next = np.roll(b, -1)
    faces_out = np.concatenate(
        [
            _grid_faces(nx, ny),
            np.column_stack([t, b, b_next]),
            np.column_stack([t, b_next, t_next]),
            np.column_stack([np.full(n_ring, c), b_next, b]),
        ]
    )
    points = np.vstack([top_points, bottom, centre])
    info = {
        "period_mm": length if between is not None else None, "thickness_mm": thickness_mm,
        "relief_depth_mm": float(np.ptp(height)), "holes_filled": int((~seen).sum()),
        "surface_faces": len(f),
        "front": "resampled as a height field from the front",
        "front_cell_mm": round(cell_mm, 3),
        "rebuilt_because": reason,
    }  # fmt: skip
    return _finish(points, faces_out, frame, start, mm_per_unit, name, info)
