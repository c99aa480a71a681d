"""The running-mould profile (seed 000 §5.1): the path a plasterer's plate edge follows, cut
from a scan or given by the user, and the flat plate with that edge, thick enough to print.

The profile convention (as in :mod:`workers.geometry.mouldings.profiles`): points (y, z) in
mm, y the projection out from the wall, z the height up the wall, from the profile's bottom
end (on the wall) to its top end (at the ceiling, or wherever it ends).

The plate is the region on the room side of the profile, closed behind by a mounting margin
(where it is nailed to its wooden stock): from the profile out to ``max(y) + margin`` and
down to ``min(z) - margin``. It is laid flat for printing: its outline in the solid's X-Y
plane with X = y and Y = z (the profile's own coordinates, unshifted), its thickness along Z
from 0. Unlike the moulding print frame of :mod:`~workers.geometry.fabrication.solid`, Z here
runs along the moulding's run (the plate stands across it when in use).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from workers.geometry.fabrication.solid import Solid, Unprintable, from_manifold

__all__ = ["douglas_peucker", "polyline_crossings", "profile_from_scan", "profile_plate"]

#: Consecutive points closer than this (mm) are one point.
_SAME_POINT_MM = 1e-9

#: Relative size of a cross product below which three points count as collinear.
_COLLINEAR = 1e-12

#: A profile's last stretch heading back to the wall within this angle of horizontal (as a
#: whole; each step within ``_RETURN_STEP_DEG``, for a scan's noise) is the return along the
#: ceiling, not cutting edge: the plate's top edge runs along it, as in the generator's plate.
_TOP_RETURN_DEG = 10.0
_RETURN_STEP_DEG = 30.0

#: Pairs of segments compared per vectorised block of the crossing test.
_BLOCK_PAIRS = 1 << 20


# ----------------------------------------------------------------------------- polylines


def _as_points(points: Any, what: str = "points") -> np.ndarray:
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{what} must be a (k, 2) array, not shape {array.shape}")
    return array


def _cross2(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _crossing_pairs(a: np.ndarray, b: np.ndarray, *, closed: bool) -> np.ndarray:
    """Index pairs (i, j), i < j, of segments ``a[i] b[i]`` and ``a[j] b[j]`` that cross or
    touch, adjacent segments excepted (``closed``: the last and first are adjacent too).

    Orientation signs are taken of plain float64 cross products, without tolerance; the
    bounding-box test settles the collinear case. (p, 2) int64, sorted."""
    n = len(a)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    j = np.arange(n)
    found = []
    rows = max(1, _BLOCK_PAIRS // max(n, 1))
    for start in range(0, n, rows):
        i = np.arange(start, min(start + rows, n))
        # bounding boxes first: most pairs are far apart, and the test settles collinear ones
        boxes = np.all((lo[i, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[i, None, :]), -1)
        boxes &= j[None, :] >= i[:, None] + 2
        if closed:
            boxes &= ~((i[:, None] == 0) & (j[None, :] == n - 1))
        rr, cc = np.nonzero(boxes)
        ii = i[rr]
        ai, bi, aj, bj = a[ii], b[ii], a[cc], b[cc]
        o1 = np.sign(_cross2(bi - ai, aj - ai))
        o2 = np.sign(_cross2(bi - ai, bj - ai))
        o3 = np.sign(_cross2(bj - aj, ai - aj))
        o4 = np.sign(_cross2(bj - aj, bi - aj))
        hit = (o1 * o2 <= 0) & (o3 * o4 <= 0)
        found.append(np.stack([ii[hit], cc[hit]], axis=1))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    return np.concatenate(found).astype(np.int64)


def _meeting_point(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """Where two segments known to cross or touch meet (one point of an overlap). (2,)"""
    d1, d2 = b1 - a1, b2 - a2
    denominator = float(_cross2(d1, d2))
    if denominator != 0.0:
        t = float(_cross2(a2 - a1, d2)) / denominator
        return a1 + min(max(t, 0.0), 1.0) * d1

    def distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        d = b - a
        t = float(np.clip(np.dot(p - a, d) / max(float(np.dot(d, d)), 1e-300), 0.0, 1.0))
        return float(np.linalg.norm(p - (a + t * d)))

    # parallel: an endpoint lying on the other segment
    candidates = [(distance(a2, a1, b1), a2), (distance(b2, a1, b1), b2)]
    candidates += [(distance(a1, a2, b2), a1), (distance(b1, a2, b2), b1)]
    return min(candidates, key=lambda item: item[0])[1]


def polyline_crossings(points: npt.ArrayLike) -> list[tuple[int, int]]:
    """Pairs of non-adjacent segments of an open polyline that cross or touch.

    Segment ``i`` joins ``points[i]`` and ``points[i + 1]``. The orientation tests are exact
    as floats (signs of float64 cross products, no tolerance), so segments that merely come
    close are not reported, and a point lying exactly on another segment is. O(k²) work,
    vectorised in blocks: fine for k up to a few thousand.

    Parameters
    ----------
    points : (k, 2) array_like of float
        The polyline's vertices, in order. Repeated consecutive points make a zero-length
        segment, which touches its neighbours' neighbours: drop them first.

    Returns
    -------
    list of (int, int)
        ``(i, j)`` with ``i + 2 <= j``, sorted.

    Raises
    ------
    ValueError
        If ``points`` is not (k, 2).
    """
    pts = _as_points(points)
    if len(pts) < 4:  # fewer than three segments: no two are non-adjacent
        return []
    pairs = _crossing_pairs(pts[:-1], pts[1:], closed=False)
    return [(int(i), int(j)) for i, j in pairs]


def douglas_peucker(points: npt.ArrayLike, *, tolerance: float) -> np.ndarray:
    """Simplify an open polyline, keeping its ends, so that no dropped point lies farther
    than ``tolerance`` from the simplified polyline's segment that replaced it.

    Parameters
    ----------
    points : (k, 2) or (k, 3) array_like of float
    tolerance : float
        Same units as ``points``; ``0`` drops only points exactly on the chord.

    Returns
    -------
    (p, d) float64
        A subsequence of ``points``, first and last kept.

    Raises
    ------
    ValueError
        If ``points`` is not a 2-D array of at least one point or ``tolerance`` is negative
        or not finite.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or len(pts) == 0:
        raise ValueError(f"points must be a (k, d) array of at least one point, not {pts.shape}")
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance must be finite and non-negative, not {tolerance}")
    if len(pts) < 3:
        return pts.copy()
    keep = np.zeros(len(pts), dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, len(pts) - 1)]
    while stack:  # iterative: a long scan polyline would overflow recursion
        first, last = stack.pop()
        if last - first < 2:
            continue
        a, b = pts[first], pts[last]
        inner = pts[first + 1 : last]
        d = b - a
        length2 = float(np.dot(d, d))
        t = np.clip((inner - a) @ d / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(inner))
        distance = np.linalg.norm(inner - (a + t[:, None] * d), axis=1)
        worst = int(np.argmax(distance))
        if distance[worst] > tolerance:
            split = first + 1 + worst
            keep[split] = True
            stack += [(first, split), (split, last)]
    return pts[keep]


def _drop_repeats(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Consecutive duplicates removed; also the input index of each kept point."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], step > _SAME_POINT_MM])[: len(points)]
    return points[keep], np.flatnonzero(keep)


def _turns(prev: np.ndarray, here: np.ndarray, after: np.ndarray) -> tuple[np.ndarray, ...]:
    """For corners ``prev -> here -> after``: straight-through and doubled-back masks."""
    u, v = here - prev, after - here
    cross = _cross2(u, v)
    scale = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    flat = np.abs(cross) <= _COLLINEAR * np.maximum(scale, 1e-300)
    forward = np.einsum("ij,ij->i", u, v) > 0
    return flat & forward, flat & ~forward


def _drop_collinear(
    points: np.ndarray, index: np.ndarray, *, closed: bool
) -> tuple[np.ndarray, ...]:
    """Points passed straight through removed (interior ones only when open); returns the
    points, their input indices and the positions (in the result) where the path doubles
    back along itself."""
    while True:
        if closed:
            prev, after = np.roll(points, 1, axis=0), np.roll(points, -1, axis=0)
            straight, back = _turns(prev, points, after)
        else:
            straight, back = np.zeros(len(points), bool), np.zeros(len(points), bool)
            if len(points) > 2:
                inner_straight, inner_back = _turns(points[:-2], points[1:-1], points[2:])
                straight[1:-1], back[1:-1] = inner_straight, inner_back
        if not straight.any():
            return points, index, np.flatnonzero(back)
        points, index = points[~straight], index[~straight]


def _signed_area(ring: np.ndarray) -> float:
    centre = ring.mean(axis=0)  # relative to the centroid: no loss far from the origin
    y, z = (ring - centre).T
    return float(0.5 * np.sum(y * np.roll(z, -1) - np.roll(y, -1) * z))


def _fmt(point: np.ndarray) -> str:
    return f"({point[0]:.1f}, {point[1]:.1f})"


# ----------------------------------------------------------------------------- the plate


def _top_return(profile: np.ndarray) -> int:
    """Index of the point where the profile's return along the top begins (the last index
    if it has none); at least 2 points are left before it."""
    steps = np.diff(profile, axis=0)
    shallow = (steps[:, 0] < 0) & (
        np.abs(steps[:, 1]) <= np.tan(np.radians(_RETURN_STEP_DEG)) * -steps[:, 0]
    )
    start = len(profile) - 1
    best = start
    while start > 1 and shallow[start - 1]:
        start -= 1
        chord = profile[-1] - profile[start]
        if abs(chord[1]) <= np.tan(np.radians(_TOP_RETURN_DEG)) * -chord[0]:
            best = start
    return best


def profile_plate(
    points: npt.ArrayLike,
    *,
    thickness_mm: float = 3.0,
    margin_mm: float | None = None,
    name: str = "profile",
) -> Solid:
    """The running-mould plate whose edge is ``points``, laid flat for printing.

    The outline is the profile followed by ``(max(y) + margin, z_last)``,
    ``(max(y) + margin, min(z) - margin)`` and ``(y_first, min(z) - margin)``, made
    counter-clockwise, with repeated and collinear points dropped; it is extruded to
    ``thickness_mm`` along Z from 0. A profile given top to bottom is reversed; a last
    stretch that returns towards the wall within 10° of horizontal (each step within 30°) is
    the ceiling, not cutting edge, and is dropped (the plate's top edge runs along it).

    Parameters
    ----------
    points : (k, 2) array_like of float
        The profile in mm, (y, z) = (projection out from the wall, height up the wall), from
        its bottom end to its top end.
    thickness_mm : float
        The plate's thickness (a zinc plate is 1-3 mm; printed ones want more).
    margin_mm : float, optional
        The mounting margin behind and below the profile; default 25 % of the profile's
        larger extent, at least 10 mm.
    name : str
        The solid's name.

    Returns
    -------
    Solid
        Closed, outward wound, positive volume; X = y, Y = z, Z through the thickness.
        ``info``: ``outline_yz_mm`` (the plate's ring, counter-clockwise, list of [y, z]),
        ``profile_yz_mm`` (the cutting edge as used), ``thickness_mm``, ``margin_mm``,
        ``edge_length_mm`` (the cutting edge's length), ``area_mm2`` (the outline's),
        ``reversed`` and ``dropped_top_return`` (bools).

    Raises
    ------
    Unprintable
        For a wrongly shaped or non-finite ``points``, fewer than 2 distinct points, zero
        extent, a profile that crosses or doubles back on itself (the message names the
        segments, segment ``i`` joining input points ``i`` and ``i + 1``, and where), a
        non-positive thickness or margin, or an outline that is not simple.
    """
    try:
        raw = _as_points(points, "the profile")
    except ValueError as error:
        raise Unprintable(str(error)) from None
    if not np.all(np.isfinite(raw)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(raw), axis=1))[0])
        raise Unprintable(f"the profile has a non-finite coordinate (point {bad})")
    if not (np.isfinite(thickness_mm) and thickness_mm > 0):
        raise Unprintable(f"the plate's thickness must be positive, not {thickness_mm} mm")
    if margin_mm is not None and not (np.isfinite(margin_mm) and margin_mm > 0):
        raise Unprintable(f"the mounting margin must be positive, not {margin_mm} mm")

    profile, index = _drop_repeats(raw)
    if len(profile) < 2:
        raise Unprintable(f"the profile needs at least 2 distinct points, not {len(profile)}")
    extent = np.ptp(profile, axis=0)
    if not float(extent.max()) > 1e-6:
        raise Unprintable("the profile has zero extent")

    crossings = _crossing_pairs(profile[:-1], profile[1:], closed=False)
    if len(crossings):
        # segment s here runs from input point index[s] to index[s + 1], repeats between:
        # the input's own segment is the last of them
        i, j = crossings[0]
        where = _meeting_point(profile[i], profile[i + 1], profile[j], profile[j + 1])
        more = f" ({len(crossings) - 1} more crossings)" if len(crossings) > 1 else ""
        raise Unprintable(
            f"the profile crosses itself: segment {index[i + 1] - 1} crosses segment "
            f"{index[j + 1] - 1} near "
            f"(y, z) = {_fmt(where)} mm{more}"
        )
    profile, index, back = _drop_collinear(profile, index, closed=False)
    if len(back):
        at = int(back[0])
        raise Unprintable(
            f"the profile doubles back on itself at point {index[at]}, "
            f"(y, z) = {_fmt(profile[at])} mm"
        )

    reversed_ = bool(profile[-1, 1] < profile[0, 1])
    if reversed_:
        profile = profile[::-1].copy()
    start = _top_return(profile)
    dropped_return = start < len(profile) - 1
    profile = profile[: start + 1]

    y, z = profile[:, 0], profile[:, 1]
    if margin_mm is None:
        margin_mm = max(0.25 * float(np.ptp(profile, axis=0).max()), 10.0)
    reach, floor = float(y.max()) + margin_mm, float(z.min()) - margin_mm
    ring = np.concatenate([profile, [(reach, z[-1]), (reach, floor), (y[0], floor)]])
    ring, _ = _drop_repeats(ring)
    if np.linalg.norm(ring[-1] - ring[0]) <= _SAME_POINT_MM:
        ring = ring[:-1]
    ring, _, back = _drop_collinear(ring, np.arange(len(ring)), closed=True)
    if len(back):
        raise Unprintable(
            f"the plate's outline is not simple: it doubles back at (y, z) = "
            f"{_fmt(ring[back[0]])} mm"
        )
    closing = _crossing_pairs(ring, np.roll(ring, -1, axis=0), closed=True)
    if len(closing):
        i, j = closing[0]
        k = len(ring)
        where = _meeting_point(ring[i], ring[(i + 1) % k], ring[j], ring[(j + 1) % k])
        raise Unprintable(
            f"the plate's outline is not simple: its edges {_fmt(ring[i])}-"
            f"{_fmt(ring[(i + 1) % k])} and {_fmt(ring[j])}-{_fmt(ring[(j + 1) % k])} mm "
            f"cross near (y, z) = {_fmt(where)} mm (the mounting margin closes the plate "
            "behind the profile, so the profile must rise from its bottom end to its top end "
            "without passing below or behind them)"
        )
    area = _signed_area(ring)
    if area < 0:
        ring, area = ring[::-1].copy(), -area
    if not area > 0:
        raise Unprintable("the plate's outline encloses no area")

    import manifold3d

    # manifold3d 4 always unions contours with the Positive fill rule (3.x took it as fillrule=)
    section = manifold3d.CrossSection([ring])
    if section.is_empty():
        raise Unprintable("the plate's outline encloses no area")
    try:
        solid = manifold3d.Manifold.extrude(section, float(thickness_mm))
    except manifold3d.ManifoldError as error:  # not expected for a simple outline
        raise Unprintable(
            f"the plate could not be built (kernel status {error.code.name})"
        ) from None
    steps = np.diff(profile, axis=0)
    info = {
        "outline_yz_mm": ring.tolist(),
        "profile_yz_mm": profile.tolist(),
        "thickness_mm": float(thickness_mm),
        "margin_mm": float(margin_mm),
        "edge_length_mm": float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
        "area_mm2": area,
        "reversed": reversed_,
        "dropped_top_return": dropped_return,
    }
    return from_manifold(solid, name, info)


# ----------------------------------------------------------------------------- from a scan


def _unit(vector: Any, what: str) -> np.ndarray:
    v = np.asarray(vector, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{what} must be a finite 3-vector, not {vector!r}")
    norm = float(np.linalg.norm(v))
    if not norm > 0:
        raise ValueError(f"{what} must not be the zero vector")
    return v / norm


def _plane_cut(
    vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, offset: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cut of a triangle mesh by the plane ``x . normal = offset``.

    Cut points are keyed by the mesh edge they lie on, so the segments of two faces sharing
    an edge share an end exactly (chaining needs no tolerance). A vertex on the plane counts
    as on its positive side (a symbolic perturbation), so every cut face has exactly two
    crossing edges.

    Returns
    -------
    points : (p, 3) float64
        One per crossed edge.
    segments : (s, 2) int64
        Indices into ``points``, one per cut face.
    cut_faces : (s,) int64
        The face each segment lies on.
    """
    distance = vertices @ normal - offset
    side = distance >= 0
    start = faces
    end = np.roll(faces, -1, axis=1)
    crossed = side[start] != side[end]  # (m, 3): exactly 0 or 2 per face
    cut_faces = np.flatnonzero(crossed.any(axis=1))
    if len(cut_faces) == 0:
        return np.zeros((0, 3)), np.zeros((0, 2), dtype=np.int64), cut_faces
    rows, cols = np.nonzero(crossed[cut_faces])  # row-major: two per face, in order
    lo = np.minimum(start[cut_faces][rows, cols], end[cut_faces][rows, cols])
    hi = np.maximum(start[cut_faces][rows, cols], end[cut_faces][rows, cols])
    keys = lo * len(vertices) + hi
    unique, inverse = np.unique(keys, return_inverse=True)
    a, b = unique // len(vertices), unique % len(vertices)
    t = distance[a] / (distance[a] - distance[b])  # sides differ, so the divisor is not 0
    points = vertices[a] + t[:, None] * (vertices[b] - vertices[a])
    return points, inverse.reshape(-1, 2).astype(np.int64), cut_faces.astype(np.int64)


def _chains(segments: np.ndarray, count: int) -> list[tuple[list[int], list[int], bool]]:
    """Chain segments (pairs of point indices) into polylines, breaking at points with other
    than two segments. Returns (point indices, segment indices, closed) per polyline."""
    degree = np.bincount(segments.reshape(-1), minlength=count)
    incident: list[list[int]] = [[] for _ in range(count)]
    for s, (u, v) in enumerate(segments):
        incident[int(u)].append(s)
        incident[int(v)].append(s)
    used = np.zeros(len(segments), dtype=bool)

    def walk(node: int, first: int) -> tuple[list[int], list[int]]:
        nodes, segs, s = [node], [], first
        while True:
            used[s] = True
            segs.append(s)
            u, v = segments[s]
            node = int(v) if int(u) == node else int(u)
            nodes.append(node)
            if degree[node] != 2:
                return nodes, segs
            nxt = [t for t in incident[node] if not used[t]]
            if not nxt:
                return nodes, segs  # back at the start of a loop
            s = nxt[0]

    out = []
    for node in np.flatnonzero(degree != 2):
        for s in incident[int(node)]:
            if not used[s]:
                nodes, segs = walk(int(node), s)
                out.append((nodes, segs, False))
    for s in range(len(segments)):
        if not used[s]:
            nodes, segs = walk(int(segments[s, 0]), s)
            out.append((nodes, segs, nodes[0] == nodes[-1]))
    return out


def profile_from_scan(
    vertices: npt.ArrayLike,
    faces: npt.ArrayLike,
    *,
    axis: npt.ArrayLike | None = None,
    at: float = 0.5,
    mm_per_unit: float = 1.0,
    wall: npt.ArrayLike | None = None,
    up: npt.ArrayLike | None = None,
    tolerance_mm: float = 0.1,
) -> np.ndarray:
    """The profile of a moulding scan: its cut by a plane across the run, as (y, z) in mm.

    The plane is perpendicular to the run axis at fraction ``at`` of the scan's extent along
    it. The cut's segments are chained into polylines (exactly, by the mesh edges they cross)
    and the longest is kept (a hole or noise may break the cut into pieces). Its frame:

    - **y** (out of the wall): along ``wall`` if given (its part across the axis); otherwise
      perpendicular to the chord from the polyline's one end to the other, towards the side
      the surface normals along the cut face on the whole (the relief faces the room; the
      wall is behind it). For a profile whose two ends lie on the wall, as a cornice's do,
      the chord is the wall line and y >= 0.
    - **z** (up the wall): ``axis × y``, the generator's right-handed frame (x along the run,
      y out, z up); flipped if ``up`` is given and points the other way. A moulding turned
      upside down is a moulding with the mirrored profile, so without ``up`` (or a signed
      ``axis`` with that handedness) which end is the bottom is a convention, not a finding.
      With ``axis=None`` the estimated axis is signed so that its largest component is
      positive.
    - The polyline runs from its lower end to its upper end, and that first point is the
      origin (0, 0).

    The polyline is then simplified by Douglas-Peucker at ``tolerance_mm``. Self-crossings
    (noise, a fold of the scan) are kept: :func:`profile_plate` reports them.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        The scan (an open surface, any pose), in ``1 / mm_per_unit`` mm.
    faces : (m, 3) array_like of int
    axis : (3,) array_like of float, optional
        The run direction; default :func:`workers.geometry.segmentation.extrusion_axis`.
    at : float
        Where to cut, as a fraction in [0, 1] of the extent along the axis.
    mm_per_unit : float
        Scale of the scan's units to mm.
    wall : (3,) array_like of float, optional
        The direction out of the wall (into the room), in the scan's frame.
    up : (3,) array_like of float, optional
        Which way is up the wall, in the scan's frame (only its sign along z is used).
    tolerance_mm : float
        Douglas-Peucker tolerance; 0 keeps every cut point off a straight line.

    Returns
    -------
    (k, 2) float64
        The profile, (y, z) mm, from its bottom end at (0, 0).

    Raises
    ------
    ValueError
        For malformed input, an axis, wall or up direction that cannot be used, a plane
        that misses the mesh, or a cut that is a closed loop (a closed solid, not a surface).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"vertices must be a non-empty (n, 3) array, not shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError("vertices must be finite")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be an (m, 3) integer array, not {f.dtype} {f.shape}")
    f = f.astype(np.int64)
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("faces index vertices that do not exist")
    if not (np.isfinite(at) and 0.0 <= at <= 1.0):
        raise ValueError(f"at is a fraction of the extent in [0, 1], not {at}")
    if not (np.isfinite(mm_per_unit) and mm_per_unit > 0):
        raise ValueError(f"mm_per_unit must be positive, not {mm_per_unit}")
    if not (np.isfinite(tolerance_mm) and tolerance_mm >= 0):
        raise ValueError(f"tolerance_mm must be non-negative, not {tolerance_mm}")

    if axis is None:
        from workers.geometry.segmentation import extrusion_axis  # heavy: import when needed

        run = np.asarray(extrusion_axis(v, f)[0], dtype=np.float64)
        run = run / np.linalg.norm(run)
        run = run * np.sign(run[np.argmax(np.abs(run))])
    else:
        run = _unit(axis, "axis")

    along = v @ run
    lo, hi = float(along.min()), float(along.max())
    offset = lo + at * (hi - lo)
    points, segments, cut_faces = _plane_cut(v, f, run, offset)
    if len(segments) == 0:
        raise ValueError(
            f"the cut at {at:g} of the scan's extent along the axis misses the mesh "
            f"(the plane at {offset:g} units, the scan spans {lo:g} to {hi:g})"
        )
    chains = _chains(segments, len(points))

    def length(chain: tuple[list[int], list[int], bool]) -> float:
        p = points[chain[0]]
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    nodes, segs, closed = max(chains, key=length)
    if closed:
        raise ValueError(
            "the cut is a closed loop: the scan looks like a closed solid; a profile is cut "
            "from an open moulding surface"
        )
    path = points[nodes]
    path = path[np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 0])]
    if len(path) < 2:
        raise ValueError(
            f"the cut at {at:g} of the scan's extent along the axis misses the mesh (it only "
            "touches it at a point)"
        )

    if wall is not None:
        out = _unit(wall, "wall")
        out = out - np.dot(out, run) * run
        if not np.linalg.norm(out) > 1e-6:
            raise ValueError("the wall direction is parallel to the moulding's axis")
        out = out / np.linalg.norm(out)
    else:
        chord = path[-1] - path[0]
        if not np.linalg.norm(chord) > 0:
            raise ValueError("the cut's two ends coincide: no chord to measure the height on")
        out = np.cross(run, chord / np.linalg.norm(chord))
        out = out / np.linalg.norm(out)
        tri = v[f[cut_faces[segs]]]
        normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
        seg_length = np.linalg.norm(np.diff(points[nodes], axis=0), axis=1)
        facing = float(np.sum(seg_length * (normals @ out)))
        if abs(facing) <= 1e-9 * float(seg_length.sum()):
            # normals say nothing (inconsistent winding): out is where the relief bulges
            facing = float(np.sum((path - path[0]) @ out))
        if facing < 0:
            out = -out
    height = np.cross(run, out)
    if up is not None:
        upward = float(np.dot(_unit(up, "up"), height))
        if abs(upward) <= 1e-6:
            raise ValueError("up is perpendicular to the profile's height direction")
        height = height * np.sign(upward)
    if np.dot(path[-1] - path[0], height) < 0:
        path = path[::-1]
    relative = (path - path[0]) * mm_per_unit
    profile = np.stack([relative @ out, relative @ height], axis=1)
    return douglas_peucker(profile, tolerance=tolerance_mm)
