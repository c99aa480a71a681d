"""Which faces of a triangle mesh pass through one another: the self-intersection check a
printable solid must pass.

Broad phase, in two parts.

* The bulk of the faces, those whose axis-aligned bounding box (AABB) is no larger than a grid
  cell, go into a uniform grid, each into the one cell holding its AABB's centre. The cell
  side is a little more than the median AABB side, so on an evenly meshed surface nearly
  every face is in the grid, and two faces whose AABBs overlap lie in the same or in
  neighbouring cells. Faces are sorted by cell (x, then y, then z), so the cells of a row are
  contiguous runs of the sorted list, and the half neighbourhood of each cell (itself and 13
  of its 26 neighbours, so each pair is met once) is walked with pointers that only move
  forward: memory is read in order, which is what makes the grid fast.
* The few faces larger than a cell (the flat back of a relief next to its finely meshed
  front, the long slivers a boolean operation leaves) go into a bounding-volume tree: sorted
  along a Morton curve, grouped by four, and boxed pairwise up to a root. Every face queries
  it for the large faces its AABB overlaps.

Narrow phase: the interval test of Möller (1997, "A fast triangle-triangle intersection
test"): each triangle is cut by the other's plane, and the two cuts, intervals on the line
where the planes meet, must overlap. Coplanar triangles are tested in their common plane with
separating axes (the six edge normals). Everything runs in float64 on coordinates centred on
the mesh, compiled by numba. Candidate pairs (AABBs overlapping, no shared vertex) are
collected in batches, and each batch is tested before the next is collected: the loop over
every neighbour of every face stays small, the memory stays bounded on a mesh crowded with
overlaps, and the search ends as soon as ``limit`` pairs are found.

Tolerance: distances below ``tolerance = relative_tolerance x`` (bounding-box diagonal) count
as zero (and the AABBs are grown by it). A vertex that lies on another face's plane up to
rounding is *on* it, and contact that does not pass through is not reported: a vertex or an
edge resting on a face without crossing it, two faces hinged on a common edge line, two
coplanar faces meeting along an edge or at a corner. Reported are pairs where one triangle
crosses the other's plane and the two cuts overlap by more than the tolerance, and coplanar
pairs whose overlap has an area (no separating axis with more than the tolerance of
clearance). The default, ``1e-8`` of the diagonal (3 nm on a 300 mm piece), is far above
float64 rounding of millimetre coordinates (around 1e-13 mm) and far below anything a
printer could resolve.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

__all__ = ["DEFAULT_RELATIVE_TOLERANCE", "self_intersecting_pairs"]

#: Distances below this fraction of the bounding-box diagonal are zero (see the module notes).
DEFAULT_RELATIVE_TOLERANCE = 1e-8

# The grid's cell side, in median AABB sides: nearly every face of an even mesh fits a cell
# (1.0 leaves too many out, 2.0 crowds the cells; 1.25 was fastest on a 330k-face sphere).
_CELL_IN_MEDIAN_SIDES = 1.25
# A face is in the grid if its AABB side is below this fraction of the cell side, so that
# rounding in the cell index can never put two overlapping faces two cells apart.
_FIT_MARGIN = 0.999
# Cell keys: x, y and z cell indices of 21 bits each.
_AXIS_BITS = 21
_AXIS_MASK = (1 << _AXIS_BITS) - 1
# Large faces per leaf of the tree.
_LEAF_SIZE = 4


def self_intersecting_pairs(
    vertices: ArrayLike,
    faces: ArrayLike,
    *,
    limit: int = 100,
    relative_tolerance: float = DEFAULT_RELATIVE_TOLERANCE,
) -> NDArray[np.int64]:
    """Pairs of faces whose triangles intersect, among faces that share no vertex.

    Faces that share a vertex (or an edge) are neighbours in a mesh and always touch there;
    they are skipped, so a fold where two neighbouring faces overlap is not found here (the
    winding check of :mod:`workers.geometry.fabrication.validation` sees most of those).
    Degenerate faces (height below the tolerance) are skipped too. Touching without passing
    through is not an intersection; see the module notes for the tolerance.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions (any unit; the tolerance is relative).
    faces : (m, 3) int
        Vertex indices of each triangle.
    limit : int, default 100
        Stop after this many pairs (a defective mesh can have millions).
    relative_tolerance : float, default DEFAULT_RELATIVE_TOLERANCE
        Distances below this fraction of the bounding-box diagonal count as zero.

    Returns
    -------
    (k, 2) int64
        Face index pairs ``(i, j)``, ``i < j``, sorted; ``k <= limit``. Which pairs are found
        when there are more than ``limit`` is arbitrary but deterministic.

    Raises
    ------
    ValueError
        If the arrays are not (n, 3) finite floats and (m, 3) indices into them, or
        ``limit`` < 1, or the tolerance is not in [0, 1).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be (n, 3), not {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must be (m, 3), not {f.shape}")
    if f.size and not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must hold integer indices, not {f.dtype}")
    f = np.ascontiguousarray(f, dtype=np.int64)
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("a face refers to a vertex that does not exist")
    if not np.isfinite(v).all():
        raise ValueError("vertices must be finite")
    if limit < 1:
        raise ValueError(f"limit must be at least 1, not {limit}")
    if not 0 <= relative_tolerance < 1:
        raise ValueError(f"relative_tolerance must be in [0, 1), not {relative_tolerance}")
    empty = np.zeros((0, 2), dtype=np.int64)
    if len(f) < 2:
        return empty

    # centred coordinates: plane offsets then lose nothing to a mesh placed far from the origin
    low, high = v.min(axis=0), v.max(axis=0)
    v = np.ascontiguousarray(v - (low + high) / 2)
    diagonal = float(np.linalg.norm(high - low))
    if diagonal == 0.0:
        return empty
    tolerance = relative_tolerance * diagonal

    box_low, box_high, normals, offsets, sides = _face_geometry(v, f, tolerance)
    usable = sides >= 0  # the others are degenerate
    if usable.sum() < 2:
        return empty
    # at least 2**-19 of the diagonal: with a cell of margin, every index fits its 21 bits
    cell = max(
        _CELL_IN_MEDIAN_SIDES * float(np.median(sides[usable])),
        diagonal / (1 << (_AXIS_BITS - 2)),
    )
    in_grid = usable & (sides < _FIT_MARGIN * cell)
    grid_faces = np.flatnonzero(in_grid)
    large_faces = np.flatnonzero(usable & ~in_grid)

    # grid faces in cell order
    origin = (low - (low + high) / 2) - cell  # a cell of margin: indices from 1
    keys = _cell_keys(box_low, box_high, grid_faces, origin, cell)
    order = np.argsort(keys, kind="stable")
    grid_faces, keys = grid_faces[order], keys[order]
    searches: list[tuple[Callable[..., tuple[NDArray[np.int64], int]], tuple[Any, ...]]] = [
        (_grid_candidates, (*_gather(f, box_low, box_high, grid_faces), grid_faces, keys))
    ]
    if len(large_faces):
        codes = _morton_codes(box_low, box_high, large_faces, low - (low + high) / 2, diagonal)
        large_faces = large_faces[np.argsort(codes, kind="stable")]
        tree = (large_faces, *_tree_boxes(box_low, box_high, large_faces))
        # every grid face against the large ones, and the large ones among themselves
        searches.append((_tree_candidates, (f, box_low, box_high, grid_faces, *tree, False)))
        searches.append((_tree_candidates, (f, box_low, box_high, large_faces, *tree, True)))

    # candidates a batch at a time, each tested before the next is collected: the memory
    # stays bounded on a mesh crowded with overlaps, and the search stops at the limit
    found: list[NDArray[np.int64]] = []
    remaining = int(limit)
    capacity = len(f) // 4 + 1024
    for kernel, arguments in searches:
        start, queries = 0, len(arguments[3])  # every kernel's fourth argument: the queries
        while start < queries and remaining:
            candidates, resume = kernel(*arguments, start, capacity)
            if resume == start:  # one face alone has more candidates than there is room for
                capacity *= 2
                continue
            pairs = _intersecting_pairs(v, f, normals, offsets, candidates, tolerance, remaining)
            found.append(pairs)
            remaining -= len(pairs)
            start = resume
    pairs = np.concatenate(found) if found else empty
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


# ----------------------------------------------------------------------------- broad phase


@njit(cache=True)
def _face_geometry(
    vertices: NDArray[np.float64], faces: NDArray[np.int64], tolerance: float
) -> tuple[
    NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
    NDArray[np.float64],
]:  # fmt: skip
    """Per face: AABB corners (m, 3) grown by ``tolerance``, unit normal (m, 3), plane offset
    (m,), and the AABB's largest side (m,), -1 for a degenerate face."""
    m = faces.shape[0]
    box_low = np.empty((m, 3))
    box_high = np.empty((m, 3))
    normals = np.zeros((m, 3))
    offsets = np.zeros(m)
    sides = np.full(m, -1.0)
    for i in range(m):
        a, b, c = faces[i, 0], faces[i, 1], faces[i, 2]
        for axis in range(3):
            va, vb, vc = vertices[a, axis], vertices[b, axis], vertices[c, axis]
            # boxes grown by the tolerance: faces that close count as touching
            box_low[i, axis] = min(va, vb, vc) - tolerance
            box_high[i, axis] = max(va, vb, vc) + tolerance
        e1x, e1y, e1z = (
            vertices[b, 0] - vertices[a, 0],
            vertices[b, 1] - vertices[a, 1],
            vertices[b, 2] - vertices[a, 2],
        )
        e2x, e2y, e2z = (
            vertices[c, 0] - vertices[a, 0],
            vertices[c, 1] - vertices[a, 1],
            vertices[c, 2] - vertices[a, 2],
        )
        e3x, e3y, e3z = e2x - e1x, e2y - e1y, e2z - e1z
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        twice_area = math.sqrt(nx * nx + ny * ny + nz * nz)
        longest = math.sqrt(
            max(
                e1x * e1x + e1y * e1y + e1z * e1z,
                e2x * e2x + e2y * e2y + e2z * e2z,
                e3x * e3x + e3y * e3y + e3z * e3z,
            )
        )
        # height = 2 area / longest edge: a face thinner than the tolerance has no usable plane
        if twice_area <= tolerance * longest or twice_area == 0.0:
            continue
        sides[i] = max(
            box_high[i, 0] - box_low[i, 0],
            box_high[i, 1] - box_low[i, 1],
            box_high[i, 2] - box_low[i, 2],
        )
        nx, ny, nz = nx / twice_area, ny / twice_area, nz / twice_area
        normals[i, 0], normals[i, 1], normals[i, 2] = nx, ny, nz
        offsets[i] = nx * vertices[a, 0] + ny * vertices[a, 1] + nz * vertices[a, 2]
    return box_low, box_high, normals, offsets, sides


@njit(cache=True)
def _gather(
    faces: NDArray[np.int64],
    box_low: NDArray[np.float64],
    box_high: NDArray[np.float64],
    chosen: NDArray[np.int64],
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """The vertex indices (k, 3) and AABB corners (k, 3) of the ``chosen`` faces, in that
    order: the grid reads them in cell order, so that neighbouring cells are near in memory."""
    corners = np.empty((len(chosen), 3), dtype=np.int64)
    low = np.empty((len(chosen), 3))
    high = np.empty((len(chosen), 3))
    for p in range(len(chosen)):
        for a in range(3):
            corners[p, a] = faces[chosen[p], a]
            low[p, a] = box_low[chosen[p], a]
            high[p, a] = box_high[chosen[p], a]
    return corners, low, high


@njit(cache=True)
def _pack(ix: int, iy: int, iz: int) -> int:
    return (ix << (2 * _AXIS_BITS)) | (iy << _AXIS_BITS) | iz


@njit(cache=True)
def _cell_keys(
    box_low: NDArray[np.float64],
    box_high: NDArray[np.float64],
    chosen: NDArray[np.int64],
    origin: NDArray[np.float64],
    cell: float,
) -> NDArray[np.int64]:
    """The packed cell index of each chosen face's AABB centre: sorting by it orders the
    faces by x, y, z cell."""
    keys = np.empty(len(chosen), dtype=np.int64)
    for k in range(len(chosen)):
        i = chosen[k]
        ix = int(math.floor(((box_low[i, 0] + box_high[i, 0]) / 2 - origin[0]) / cell))
        iy = int(math.floor(((box_low[i, 1] + box_high[i, 1]) / 2 - origin[1]) / cell))
        iz = int(math.floor(((box_low[i, 2] + box_high[i, 2]) / 2 - origin[2]) / cell))
        keys[k] = _pack(ix, iy, iz)
    return keys


@njit(cache=True, inline="always")
def _candidate(
    faces: NDArray[np.int64],
    box_low: NDArray[np.float64],
    box_high: NDArray[np.float64],
    i: int,
    j: int,
) -> bool:
    """Whether the AABBs of faces ``i`` and ``j`` overlap and the faces share no vertex.
    Without branches: it runs for every neighbour of every face and rejects most."""
    apart = (
        (box_low[i, 0] > box_high[j, 0])
        | (box_low[j, 0] > box_high[i, 0])
        | (box_low[i, 1] > box_high[j, 1])
        | (box_low[j, 1] > box_high[i, 1])
        | (box_low[i, 2] > box_high[j, 2])
        | (box_low[j, 2] > box_high[i, 2])
    )
    if apart:
        return False
    a0, a1, a2 = faces[i, 0], faces[i, 1], faces[i, 2]
    b0, b1, b2 = faces[j, 0], faces[j, 1], faces[j, 2]
    shared = (
        (a0 == b0) | (a0 == b1) | (a0 == b2)
        | (a1 == b0) | (a1 == b1) | (a1 == b2)
        | (a2 == b0) | (a2 == b1) | (a2 == b2)
    )  # fmt: skip
    return not shared


@njit(cache=True)
def _grid_candidates(
    corners: NDArray[np.int64],
    low: NDArray[np.float64],
    high: NDArray[np.float64],
    grid_faces: NDArray[np.int64],
    keys: NDArray[np.int64],
    start: int,
    capacity: int,
) -> tuple[NDArray[np.int64], int]:
    """Candidate pairs among the grid faces, given in cell order (``grid_faces`` and their
    ``corners``, AABB ``low`` and ``high`` corners and cell ``keys``), from the face at
    ``start`` on: as many faces' as fit ``capacity``, as (k, 2) face indices, and the
    position to resume at (``len(keys)`` when done)."""
    n = len(keys)
    found = np.empty((capacity, 2), dtype=np.int64)
    count = 0
    # the rest of a face's cell and the next in its row, then the three cells of four rows
    # ahead: (x, y + 1) and (x + 1, y - 1 ... y + 1)
    row_dx = (0, 1, 1, 1)
    row_dy = (1, -1, 0, 1)
    row_start = np.full(4, start, dtype=np.int64)
    for p in range(start, n):
        before = count
        key = keys[p]
        x, y, z = key >> (2 * _AXIS_BITS), (key >> _AXIS_BITS) & _AXIS_MASK, key & _AXIS_MASK
        for r in range(-1, 4):
            if r < 0:
                q, last = p + 1, key + 1
            else:
                first = _pack(x + row_dx[r], y + row_dy[r], z - 1)
                last = first + 2
                while row_start[r] < n and keys[row_start[r]] < first:
                    row_start[r] += 1
                q = row_start[r]
            while q < n and keys[q] <= last:
                if _candidate(corners, low, high, p, q):
                    if count == capacity:  # no room for all of this face's: resume at it
                        return found[:before], p
                    found[count, 0], found[count, 1] = grid_faces[p], grid_faces[q]
                    count += 1
                q += 1
    return found[:count], n


@njit(cache=True)
def _morton_codes(
    box_low: NDArray[np.float64],
    box_high: NDArray[np.float64],
    chosen: NDArray[np.int64],
    low: NDArray[np.float64],
    diagonal: float,
) -> NDArray[np.int64]:
    """Morton (z-order) codes of the chosen faces' AABB centres, 20 bits per axis."""
    codes = np.zeros(len(chosen), dtype=np.int64)
    scale = ((1 << 20) - 1) / diagonal
    for k in range(len(chosen)):
        i = chosen[k]
        code = 0
        for axis in range(3):
            centre = (box_low[i, axis] + box_high[i, axis]) / 2
            index = min(max(int((centre - low[axis]) * scale), 0), (1 << 20) - 1)
            for bit in range(20):
                code |= ((index >> bit) & 1) << (3 * bit + axis)
        codes[k] = code
    return codes


@njit(cache=True)
def _tree_boxes(
    box_low: NDArray[np.float64], box_high: NDArray[np.float64], tree_faces: NDArray[np.int64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The boxes of a complete binary tree over ``tree_faces`` (in Morton order), as a heap:
    node 1 is the root, node k's children are 2k and 2k + 1, and the ``leaves`` nodes from
    ``leaves`` on hold ``_LEAF_SIZE`` consecutive faces each; an empty node's box is
    inverted, so that nothing overlaps it."""
    leaves = 1
    while leaves * _LEAF_SIZE < len(tree_faces):
        leaves *= 2
    low = np.full((2 * leaves, 3), np.inf)
    high = np.full((2 * leaves, 3), -np.inf)
    for k in range(len(tree_faces)):
        node = leaves + k // _LEAF_SIZE
        for a in range(3):
            low[node, a] = min(low[node, a], box_low[tree_faces[k], a])
            high[node, a] = max(high[node, a], box_high[tree_faces[k], a])
    for node in range(leaves - 1, 0, -1):
        for a in range(3):
            low[node, a] = min(low[2 * node, a], low[2 * node + 1, a])
            high[node, a] = max(high[2 * node, a], high[2 * node + 1, a])
    return low, high


@njit(cache=True)
def _tree_candidates(
    faces: NDArray[np.int64],
    box_low: NDArray[np.float64],
    box_high: NDArray[np.float64],
    queries: NDArray[np.int64],
    tree_faces: NDArray[np.int64],
    tree_low: NDArray[np.float64],
    tree_high: NDArray[np.float64],
    later_only: bool,
    start: int,
    capacity: int,
) -> tuple[NDArray[np.int64], int]:
    """Candidate pairs of the query faces from the one at ``start`` on with the tree's
    faces: as many queries' as fit ``capacity``, as (k, 2) face indices, and the position to
    resume at (``len(queries)`` when done). With ``later_only`` the queries are the tree's
    faces themselves, and each pair is taken once (the partner later in order)."""
    leaves = len(tree_low) // 2
    found = np.empty((capacity, 2), dtype=np.int64)
    count = 0
    stack = np.empty(64, dtype=np.int64)
    for k in range(start, len(queries)):
        before = count
        i = queries[k]
        depth = 0
        stack[0] = 1
        while depth >= 0:
            node = stack[depth]
            depth -= 1
            apart = (
                (box_low[i, 0] > tree_high[node, 0])
                | (tree_low[node, 0] > box_high[i, 0])
                | (box_low[i, 1] > tree_high[node, 1])
                | (tree_low[node, 1] > box_high[i, 1])
                | (box_low[i, 2] > tree_high[node, 2])
                | (tree_low[node, 2] > box_high[i, 2])
            )
            if apart:
                continue
            if node < leaves:
                stack[depth + 1], stack[depth + 2] = 2 * node, 2 * node + 1
                depth += 2
                continue
            first = (node - leaves) * _LEAF_SIZE
            for t in range(first, min(first + _LEAF_SIZE, len(tree_faces))):
                if later_only and t <= k:
                    continue
                j = tree_faces[t]
                if _candidate(faces, box_low, box_high, i, j):
                    if count == capacity:  # no room for all of this face's: resume at it
                        return found[:before], k
                    found[count, 0], found[count, 1] = i, j
                    count += 1
    return found[:count], len(queries)


@njit(cache=True)
def _intersecting_pairs(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    normals: NDArray[np.float64],
    offsets: NDArray[np.float64],
    candidates: NDArray[np.int64],
    tolerance: float,
    limit: int,
) -> NDArray[np.int64]:
    """The first ``limit`` candidate pairs whose triangles intersect, as ``(i, j)``,
    ``i < j``."""
    found = np.empty((min(limit, len(candidates)), 2), dtype=np.int64)
    count = 0
    for k in range(len(candidates)):
        i, j = candidates[k, 0], candidates[k, 1]
        if _triangles_intersect(vertices, faces, normals, offsets, i, j, tolerance):
            found[count, 0], found[count, 1] = min(i, j), max(i, j)
            count += 1
            if count == limit:
                break
    return found[:count]


# ----------------------------------------------------------------------------- narrow phase


@njit(cache=True)
def _plane_distances(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    normals: NDArray[np.float64],
    offsets: NDArray[np.float64],
    plane: int,
    face: int,
    tolerance: float,
) -> tuple[float, float, float]:
    """Signed distances of ``face``'s vertices to ``plane``'s plane, snapped to 0 within the
    tolerance."""
    nx, ny, nz = normals[plane, 0], normals[plane, 1], normals[plane, 2]
    a, b, c = faces[face, 0], faces[face, 1], faces[face, 2]
    offset = offsets[plane]
    d0 = nx * vertices[a, 0] + ny * vertices[a, 1] + nz * vertices[a, 2] - offset
    d1 = nx * vertices[b, 0] + ny * vertices[b, 1] + nz * vertices[b, 2] - offset
    d2 = nx * vertices[c, 0] + ny * vertices[c, 1] + nz * vertices[c, 2] - offset
    return (
        0.0 if abs(d0) <= tolerance else d0,
        0.0 if abs(d1) <= tolerance else d1,
        0.0 if abs(d2) <= tolerance else d2,
    )


@njit(cache=True)
def _triangles_intersect(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    normals: NDArray[np.float64],
    offsets: NDArray[np.float64],
    i: int,
    j: int,
    tolerance: float,
) -> bool:
    dj0, dj1, dj2 = _plane_distances(vertices, faces, normals, offsets, i, j, tolerance)
    if (dj0 > 0 and dj1 > 0 and dj2 > 0) or (dj0 < 0 and dj1 < 0 and dj2 < 0):
        return False
    di0, di1, di2 = _plane_distances(vertices, faces, normals, offsets, j, i, tolerance)
    if (di0 > 0 and di1 > 0 and di2 > 0) or (di0 < 0 and di1 < 0 and di2 < 0):
        return False
    if dj0 == 0 and dj1 == 0 and dj2 == 0:
        return _coplanar_overlap(vertices, faces, normals, i, j, tolerance)
    if di0 == 0 and di1 == 0 and di2 == 0:
        return _coplanar_overlap(vertices, faces, normals, j, i, tolerance)
    j_crosses = max(dj0, dj1, dj2) > 0 and min(dj0, dj1, dj2) < 0
    i_crosses = max(di0, di1, di2) > 0 and min(di0, di1, di2) < 0
    if not (i_crosses or j_crosses):  # each only touches the other's plane: no passing through
        return False
    # the line where the planes meet, and each triangle's cut along it
    lx = normals[i, 1] * normals[j, 2] - normals[i, 2] * normals[j, 1]
    ly = normals[i, 2] * normals[j, 0] - normals[i, 0] * normals[j, 2]
    lz = normals[i, 0] * normals[j, 1] - normals[i, 1] * normals[j, 0]
    length = math.sqrt(lx * lx + ly * ly + lz * lz)
    if length == 0.0:
        return _coplanar_overlap(vertices, faces, normals, i, j, tolerance)
    lx, ly, lz = lx / length, ly / length, lz / length
    low_i, high_i = _cut_interval(vertices, faces, i, di0, di1, di2, lx, ly, lz)
    low_j, high_j = _cut_interval(vertices, faces, j, dj0, dj1, dj2, lx, ly, lz)
    return min(high_i, high_j) - max(low_i, low_j) > tolerance


@njit(cache=True)
def _cut_interval(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    face: int,
    d0: float,
    d1: float,
    d2: float,
    lx: float,
    ly: float,
    lz: float,
) -> tuple[float, float]:
    """The span, along the unit direction ``l``, of where ``face`` meets a plane, given its
    vertices' distances ``d`` to that plane (not all of one strict sign)."""
    a, b, c = faces[face, 0], faces[face, 1], faces[face, 2]
    pa = lx * vertices[a, 0] + ly * vertices[a, 1] + lz * vertices[a, 2]
    pb = lx * vertices[b, 0] + ly * vertices[b, 1] + lz * vertices[b, 2]
    pc = lx * vertices[c, 0] + ly * vertices[c, 1] + lz * vertices[c, 2]
    low, high = np.inf, -np.inf
    for d_here, d_next, p_here, p_next in ((d0, d1, pa, pb), (d1, d2, pb, pc), (d2, d0, pc, pa)):
        if d_here == 0.0:  # a vertex on the plane
            low, high = min(low, p_here), max(high, p_here)
        elif d_here * d_next < 0.0:  # an edge through the plane
            point = p_here + d_here / (d_here - d_next) * (p_next - p_here)
            low, high = min(low, point), max(high, point)
    return low, high


@njit(cache=True)
def _coplanar_overlap(
    vertices: NDArray[np.float64],
    faces: NDArray[np.int64],
    normals: NDArray[np.float64],
    plane: int,
    other: int,
    tolerance: float,
) -> bool:
    """Whether two triangles lying in ``plane``'s plane overlap with an area: separating axes
    over their six edge normals, in 2D coordinates on that plane."""
    corner = vertices[faces[plane, 0]]
    u = vertices[faces[plane, 1]] - corner
    u /= math.sqrt((u * u).sum())
    normal = normals[plane]
    w = np.array(
        [
            normal[1] * u[2] - normal[2] * u[1],
            normal[2] * u[0] - normal[0] * u[2],
            normal[0] * u[1] - normal[1] * u[0],
        ]
    )
    flat = np.empty((2, 3, 2))
    for t in range(2):
        face = plane if t == 0 else other
        for k in range(3):
            offset = vertices[faces[face, k]] - corner
            flat[t, k, 0] = (offset * u).sum()
            flat[t, k, 1] = (offset * w).sum()
    for t in range(2):
        for k in range(3):
            n = (k + 1) % 3
            ax = -(flat[t, n, 1] - flat[t, k, 1])
            ay = flat[t, n, 0] - flat[t, k, 0]
            norm = math.sqrt(ax * ax + ay * ay)
            if norm == 0.0:
                continue
            ax, ay = ax / norm, ay / norm
            low_a, high_a, low_b, high_b = np.inf, -np.inf, np.inf, -np.inf
            for c in range(3):
                pa = ax * flat[0, c, 0] + ay * flat[0, c, 1]
                pb = ax * flat[1, c, 0] + ay * flat[1, c, 1]
                low_a, high_a = min(low_a, pa), max(high_a, pa)
                low_b, high_b = min(low_b, pb), max(high_b, pb)
            if high_a <= low_b + tolerance or high_b <= low_a + tolerance:
                return False
    return True
