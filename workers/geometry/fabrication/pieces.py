"""Printer-sized pieces: cut a solid that is too big for the build volume into a grid of
pieces that each fit, joined by printed pins.

The idea of Chopper (Luo et al. 2012), simplified to axis-aligned planar cuts: a moulding is
long along X and modest across, so the cross-section (Y, Z) is cut into as few cells as will
place at all, and then the run is cut across X into as few pieces as fit. When the motif
period is known the X cuts may fall on motif boundaries, where a seam shows least.

Each cut joint gets up to ``PinSpec.per_cut`` cylindrical pins: a pin grows from the lower
piece (lower along the cut axis) across the cut plane into a matching, slightly larger blind
hole in the higher piece, so the pieces register when glued. Pins are only put where the cut
face, inset by the hole radius and an edge margin, still has material over the whole depth
of the joint.
"""

from __future__ import annotations

import math
import numbers
from bisect import bisect_right
from dataclasses import dataclass, field
from itertools import product
from typing import TYPE_CHECKING, Any

import numpy as np

from .printer import Placement, placement
from .solid import DEFAULT_BUILD_VOLUME_MM, Solid, Unprintable, from_manifold, to_manifold

if TYPE_CHECKING:
    from manifold3d import CrossSection, Manifold

__all__ = ["PinSpec", "Split", "max_run_length", "run_count", "split_to_fit"]

_AXES = "xyz"
_Cell = tuple[int, int, int]  # a grid cell (ix, iy, iz)
#: the thinnest piece along the run worth printing, mm
_MIN_SLAB_MM = 1.0
#: "a few" cross-section cells: if none of these hold a thin slab, the build volume is hopeless
_FEW_SECTION_CELLS = 16
#: a hole is this much deeper than its pin is long, mm, so glue and sag do not hold it apart
_HOLE_EXTRA_MM = 0.5
#: how far a pin reaches back into its own piece, mm: an overlap, not a coplanar union
_PIN_OVERLAP_MM = 1.0
#: how far a hole's cutter starts below the cut plane, mm, for the same reason
_HOLE_LEAD_MM = 1.0
_PIN_SEGMENTS = 24
#: the joint's material is checked on slices at most this far apart along the pin, mm
_SLICE_STEP_MM = 2.0
#: slices next to a cut plane are taken this far inside the piece, mm (not on its face)
_FACE_EPS_MM = 1e-3
#: safety on the largest length found by bisection, mm
_FIT_EPS_MM = 1e-6

# rotations taking the cut axis to z, cyclic so they keep handedness: rows are (u, v, w)
_TO_CUT_FRAME: dict[int, np.ndarray] = {
    0: np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),  # (y, z, x)
    1: np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),  # (z, x, y)
    2: np.eye(3),
}


@dataclass(frozen=True)
class PinSpec:
    """Printed pins that register neighbouring pieces across a cut.

    ``diameter_mm`` of the pin; ``length_mm`` it reaches into the neighbour on each side of
    the cut (its hole is ``length_mm + 0.5`` deep); ``clearance_mm`` by which the hole's
    radius exceeds the pin's; ``edge_margin_mm`` of material kept between a hole and the
    piece's surface; ``per_cut`` pins at most per joint.
    """

    diameter_mm: float = 5.0
    length_mm: float = 8.0
    clearance_mm: float = 0.2
    edge_margin_mm: float = 3.0
    per_cut: int = 2

    def __post_init__(self) -> None:
        for name in ("diameter_mm", "length_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"PinSpec.{name} must be positive and finite, got {value!r}")
        for name in ("clearance_mm", "edge_margin_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"PinSpec.{name} must be >= 0 and finite, got {value!r}")
        if isinstance(self.per_cut, bool) or not isinstance(self.per_cut, int):
            raise ValueError(f"PinSpec.per_cut must be an int, got {self.per_cut!r}")
        if self.per_cut < 1:
            raise ValueError(
                f"PinSpec.per_cut must be >= 1 (pins=None for none), got {self.per_cut}"
            )

    @property
    def hole_radius_mm(self) -> float:
        return self.diameter_mm / 2.0 + self.clearance_mm

    @property
    def hole_depth_mm(self) -> float:
        return self.length_mm + _HOLE_EXTRA_MM


@dataclass(frozen=True)
class Split:
    """A solid cut into printer-sized pieces.

    ``pieces`` named ``piece-01``, ``piece-02``... in order along X (then Y, then Z), each with
    ``info`` (index, bounds_mm, cell, neighbours, pins, placement, parts); ``cuts`` one dict per
    cut plane (``axis``, ``at_mm``, ``pins``, ``note``); ``grid`` the pieces per axis (x, y, z);
    ``on_motif_boundaries`` whether the X cuts fall on multiples of the motif period;
    ``volume_mm3`` of the whole solid; ``pin_volume_mm3`` the net volume the pins add and the
    holes remove (negative: a hole is wider and deeper than its pin), 0 without pins.
    """

    pieces: list[Solid]
    cuts: list[dict[str, Any]] = field(default_factory=list)
    grid: tuple[int, int, int] = (1, 1, 1)
    on_motif_boundaries: bool = False
    volume_mm3: float = 0.0
    pin_volume_mm3: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """A JSON-friendly summary, without the meshes."""
        return {
            "piece_count": len(self.pieces),
            "pieces": [{"name": piece.name, **piece.info} for piece in self.pieces],
            "cuts": [dict(cut) for cut in self.cuts],
            "grid": list(self.grid),
            "on_motif_boundaries": self.on_motif_boundaries,
            "volume_mm3": self.volume_mm3,
            "pin_volume_mm3": self.pin_volume_mm3,
        }


# --- planning the grid -------------------------------------------------------------------


def max_run_length(cell_y: float, cell_z: float, build_volume: tuple[float, float, float]) -> float:
    """The longest X length (mm) of a box with cross-section ``cell_y`` x ``cell_z`` that
    ``placement`` accepts; 0 if not even a sliver of it fits. Bisection: fitting is monotone
    in the length (a shorter box fits wherever a longer one does)."""
    if placement(np.array([0.0, cell_y, cell_z]), build_volume) is None:
        return 0.0
    lo = 0.0
    hi = max(math.hypot(build_volume[0], build_volume[1]), build_volume[2]) + 1.0
    for _ in range(36):  # to well under a micrometre
        mid = 0.5 * (lo + hi)
        if placement(np.array([mid, cell_y, cell_z]), build_volume) is None:
            hi = mid
        else:
            lo = mid
    return max(lo - _FIT_EPS_MM, 0.0)


def run_count(length: float, max_len: float, reserve: float) -> int | None:
    """Equal pieces along X for a run of ``length``: 1 if it fits whole, else the fewest n
    with ``length / n + reserve <= max_len`` (each piece but the last carries a pin); None if
    no piece worth printing fits."""
    if length <= max_len:
        return 1
    usable = max_len - reserve
    if usable < _MIN_SLAB_MM:
        return None
    return max(2, math.ceil(length / usable - 1e-9))


def _cell_section(extent: float, count: int, reserve: float) -> float:
    """A cell's size along a cross-section axis, with room for a pin if that axis is cut."""
    return extent / count + (reserve if count > 1 else 0.0)


def _holds_slab(
    extents: np.ndarray, ny: int, nz: int, reserve: float, build_volume: tuple[float, float, float]
) -> bool:
    """Whether a cell of the (ny, nz) cross-section grid fits with the least X length that
    makes a useful piece (the whole run if shorter, else a thin slab plus its pin)."""
    need = min(float(extents[0]), _MIN_SLAB_MM + reserve)
    cell = [
        need,
        _cell_section(float(extents[1]), ny, reserve),
        _cell_section(float(extents[2]), nz, reserve),
    ]
    return placement(np.array(cell), build_volume) is not None


@dataclass
class _Plan:
    counts: list[int]  # pieces along x, y, z
    max_len: float  # the longest X piece (pin included) a cell holds
    motif_cuts: list[float] | None = None  # X cuts on motif boundaries, if chosen


def _plan_grid(
    extents: np.ndarray,
    *,
    build_volume: tuple[float, float, float],
    reserve: float,
    max_pieces: int,
) -> _Plan:
    """The grid with the fewest pieces; ties go to fewer cross-section cells, then to fewer
    Z cuts (cutting a relief parallel to its back shows more than cutting it across)."""
    length_x, length_y, length_z = (float(v) for v in extents)
    bx, by, bz = build_volume
    few = [
        (ny, nz)
        for ny in range(1, _FEW_SECTION_CELLS + 1)
        for nz in range(1, _FEW_SECTION_CELLS // ny + 1)
    ]
    if not any(_holds_slab(extents, ny, nz, reserve, build_volume) for ny, nz in few):
        pin_note = f"; each piece also needs {reserve:g} mm for its pin" if reserve else ""
        raise Unprintable(
            f"the build volume {bx:g} x {by:g} x {bz:g} mm cannot hold even a thin slab of the "
            f"{length_y:.4g} x {length_z:.4g} mm cross-section (cut into up to "
            f"{_FEW_SECTION_CELLS} cells){pin_note}"
        )

    # cells smaller than a slab are never worth it, which bounds the search
    max_ny = min(max_pieces, max(1, math.ceil(length_y / _MIN_SLAB_MM)))
    max_nz = min(max_pieces, max(1, math.ceil(length_z / _MIN_SLAB_MM)))
    # no cell runs longer than a sliver of a cross-section does: a floor on the X count
    nx_floor = run_count(length_x, max_run_length(0.0, 0.0, build_volume), reserve) or 1
    best_key: tuple[int, int, int, int] | None = None
    best: _Plan | None = None
    for ny in range(1, max_ny + 1):
        if best_key is not None and ny * nx_floor > best_key[0]:
            break
        for nz in range(1, min(max_nz, max_pieces // ny) + 1):
            if best_key is not None and ny * nz * nx_floor > best_key[0]:
                break
            if not _holds_slab(extents, ny, nz, reserve, build_volume):
                continue  # one placement call rules the cell out before any bisection
            max_len = max_run_length(
                _cell_section(length_y, ny, reserve),
                _cell_section(length_z, nz, reserve),
                build_volume,
            )
            nx = run_count(length_x, max_len, reserve)
            if nx is None:
                continue
            key = (nx * ny * nz, ny * nz, nz, ny)
            if best_key is None or key < best_key:
                best_key, best = key, _Plan([nx, ny, nz], max_len)
            if nx == 1:
                break  # more Z cuts cannot shorten the run any further
    if best is None or best_key is None:
        raise Unprintable(
            f"no grid of at most {max_pieces} pieces fits the build volume {bx:g} x {by:g} x "
            f"{bz:g} mm for a solid of {length_x:.4g} x {length_y:.4g} x {length_z:.4g} mm"
        )
    if best_key[0] > max_pieces:
        nx, ny, nz = best.counts
        raise Unprintable(
            f"the solid of {length_x:.4g} x {length_y:.4g} x {length_z:.4g} mm needs at least "
            f"{best_key[0]} pieces ({nx} x {ny} x {nz}) to fit the build volume {bx:g} x {by:g} "
            f"x {bz:g} mm, more than max_pieces={max_pieces}"
        )
    return best


#: How far before a motif boundary a joint is cut (see _motif_cuts).
_SEAM_CLEARANCE_MM = 0.5


def _motif_cuts(
    lo: float, hi: float, *, period: float, max_len: float, reserve: float
) -> list[float] | None:
    """X cuts on motif boundaries (multiples of ``period``), greedily as far as each piece
    reaches (optimal for covering an interval with pieces of bounded length): every piece but
    the last carries a pin, so it reaches ``max_len - reserve``. None if a motif is longer
    than a piece can be."""
    first = math.ceil((lo + _MIN_SLAB_MM) / period)
    last = math.floor((hi - _MIN_SLAB_MM) / period)
    # just short of each boundary: a run's seams lie on the boundaries, and a cut through the
    # seam's own faces is a degenerate Boolean (overlapping triangles in the cut face)
    clearance = min(_SEAM_CLEARANCE_MM, 0.02 * period)
    boundaries = [k * period - clearance for k in range(first, last + 1)]
    cuts: list[float] = []
    start = lo
    while hi - start > max_len:
        reach = start + max_len - reserve
        index = bisect_right(boundaries, reach) - 1
        if index < 0 or boundaries[index] < start + _MIN_SLAB_MM:
            return None
        start = boundaries[index]
        cuts.append(start)
    return cuts


def _cut_positions(plan: _Plan, bounds: np.ndarray) -> list[list[float]]:
    """The cut planes along each axis: equally spaced, or on motif boundaries along X."""
    positions: list[list[float]] = []
    for axis, count in enumerate(plan.counts):
        if axis == 0 and plan.motif_cuts is not None:
            positions.append(list(plan.motif_cuts))
            continue
        lo, hi = float(bounds[0, axis]), float(bounds[1, axis])
        positions.append([lo + (hi - lo) * i / count for i in range(1, count)])
    return positions


# --- cutting -------------------------------------------------------------------------------


def _split_along(manifold: Manifold, axis: int, positions: list[float]) -> list[Manifold]:
    """The slabs of ``manifold`` between consecutive planes normal to ``axis``, low to high.

    Cut at the middle plane first and recurse, so each level of cuts passes over the mesh once
    (n log n rather than n^2 / 2 for a long run cut from one end)."""
    if not positions:
        return [manifold]
    normal = [0.0, 0.0, 0.0]
    normal[axis] = 1.0
    middle = len(positions) // 2
    upper, lower = manifold.split_by_plane(normal, positions[middle])
    return _split_along(lower, axis, positions[:middle]) + _split_along(
        upper, axis, positions[middle + 1 :]
    )


def _cut_grid(manifold: Manifold, positions: list[list[float]]) -> dict[_Cell, Manifold]:
    """The non-empty pieces of the grid, keyed by cell (ix, iy, iz)."""
    cells: dict[_Cell, Manifold] = {}
    for ix, slab in enumerate(_split_along(manifold, 0, positions[0])):
        if slab.is_empty():
            continue
        for iy, bar in enumerate(_split_along(slab, 1, positions[1])):
            if bar.is_empty():
                continue
            for iz, block in enumerate(_split_along(bar, 2, positions[2])):
                if not block.is_empty() and block.volume() > 0.0:
                    cells[(ix, iy, iz)] = block
    return cells


# --- pins ----------------------------------------------------------------------------------


def _step(cell: _Cell, axis: int, delta: int) -> _Cell:
    """The neighbouring cell ``delta`` steps along ``axis``."""
    moved = list(cell)
    moved[axis] += delta
    return (moved[0], moved[1], moved[2])


def _hole_polygon_radius(spec: PinSpec) -> float:
    """The hole's polygon is circumscribed about its circle (the clearance is at least as
    asked); its corners reach this far from the axis, mm."""
    return spec.hole_radius_mm / math.cos(math.pi / _PIN_SEGMENTS)


def _affine(rotation: np.ndarray) -> np.ndarray:
    return np.hstack([rotation, np.zeros((3, 1))])


def _cell_range(
    positions: list[float], index: int, lo: float, hi: float
) -> tuple[float, float, bool, bool]:
    """The span of cell ``index`` between cut planes (or the solid's bounds, widened a little),
    and whether each end is an interior cut."""
    start = positions[index - 1] if index > 0 else lo - 1.0
    stop = positions[index] if index < len(positions) else hi + 1.0
    return start, stop, index > 0, index < len(positions)


def _spread_points(region: CrossSection, count: int, min_gap: float) -> np.ndarray:
    """Up to ``count`` points (k, 2) of ``region``'s outline, as far apart as can be: the
    farthest pair of its convex hull, then greedily the point farthest from those chosen;
    none closer than ``min_gap``. Outline vertices of an inset region are all valid centres."""
    points = np.vstack([np.asarray(p, dtype=np.float64) for p in region.to_polygons()])
    if count == 1 or len(points) == 1:
        centre = points.mean(axis=0)
        return points[[int(np.argmin(np.linalg.norm(points - centre, axis=1)))]]
    candidates = points
    if len(points) > 3:
        from scipy.spatial import ConvexHull, QhullError

        try:
            candidates = points[ConvexHull(points).vertices]
        except QhullError:  # collinear outline: any of its points will do
            candidates = points
    gaps = np.linalg.norm(candidates[:, None, :] - candidates[None, :, :], axis=2)
    i, j = np.unravel_index(int(np.argmax(gaps)), gaps.shape)
    if gaps[i, j] < min_gap:
        centre = points.mean(axis=0)
        return points[[int(np.argmin(np.linalg.norm(points - centre, axis=1)))]]
    chosen = [candidates[i], candidates[j]]
    while len(chosen) < count:
        nearest = np.min(
            np.linalg.norm(points[:, None, :] - np.array(chosen)[None, :, :], axis=2), axis=1
        )
        best = int(np.argmax(nearest))
        if nearest[best] < min_gap:
            break
        chosen.append(points[best])
    return np.array(chosen)


@dataclass
class _Joint:
    """The pins of one cut plane, gathered over the pairs of pieces it separates."""

    axis: int
    at_mm: float
    pins: int = 0
    pairs: int = 0
    thin: int = 0
    short: int = 0


def _joint_region(
    lower: Manifold,
    upper: Manifold,
    *,
    axis: int,
    at: float,
    spec: PinSpec,
    rectangle: CrossSection | None,
) -> CrossSection:
    """Where a pin may stand on the cut plane, in the cut frame (u, v): the material present on
    both sides over the whole joint depth, kept inside ``rectangle``, inset by the hole radius
    plus the edge margin."""
    import manifold3d

    frame = _affine(_TO_CUT_FRAME[axis])
    lower_c, upper_c = lower.transform(frame), upper.transform(frame)
    overlap = min(_PIN_OVERLAP_MM, spec.length_mm)
    depth = spec.hole_depth_mm
    steps = max(1, math.ceil(depth / _SLICE_STEP_MM))
    sections = [lower_c.slice(at - _FACE_EPS_MM), lower_c.slice(at - overlap)]
    sections += [upper_c.slice(at + max(_FACE_EPS_MM, depth * k / steps)) for k in range(steps + 1)]
    if rectangle is not None:
        sections.append(rectangle)
    face = manifold3d.CrossSection.batch_boolean(sections, manifold3d.OpType.Intersect)
    if face.is_empty():
        return face
    inset = _hole_polygon_radius(spec) + spec.edge_margin_mm
    return face.offset(-inset, manifold3d.JoinType.Round)


def _pin_cutters(
    points: np.ndarray, *, axis: int, at: float, spec: PinSpec
) -> tuple[list[Manifold], list[Manifold]]:
    """The pins (to add to the lower piece) and holes (to take from the higher one) at
    ``points`` (k, 2) of the cut plane, in the solid's frame. The pin's polygon is inscribed in
    its circle and the hole's circumscribed about its own, so the clearance is at least as
    asked."""
    import manifold3d

    back = _affine(_TO_CUT_FRAME[axis].T)
    overlap = min(_PIN_OVERLAP_MM, spec.length_mm)
    hole_radius = _hole_polygon_radius(spec)
    pins, holes = [], []
    for u, v in points:
        pin = manifold3d.Manifold.cylinder(
            overlap + spec.length_mm, spec.diameter_mm / 2.0, quality=_PIN_SEGMENTS
        )
        hole = manifold3d.Manifold.cylinder(
            _HOLE_LEAD_MM + spec.hole_depth_mm, hole_radius, quality=_PIN_SEGMENTS
        )
        pins.append(pin.translate([u, v, at - overlap]).transform(back))
        holes.append(hole.translate([u, v, at - _HOLE_LEAD_MM]).transform(back))
    return pins, holes


def _add_pins(
    cells: dict[_Cell, Manifold],
    positions: list[list[float]],
    bounds: np.ndarray,
    spec: PinSpec,
) -> tuple[dict[_Cell, Manifold], list[_Joint], dict[_Cell, list[dict[str, Any]]]]:
    """Pins across every joint between neighbouring pieces; the pinned pieces, the joints and
    each cell's pin records."""
    import manifold3d

    overlap = min(_PIN_OVERLAP_MM, spec.length_mm)
    # a pin and its hole reach this far from the cut plane on either side
    reach = max(overlap, _HOLE_LEAD_MM) + spec.hole_depth_mm
    # the thinnest piece that takes a hole at one end and a pin at the other
    min_span = spec.hole_depth_mm + overlap + spec.edge_margin_mm
    min_gap = 2.0 * _hole_polygon_radius(spec) + spec.edge_margin_mm
    counts = [len(p) + 1 for p in positions]
    adds: dict[_Cell, list[Manifold]] = {cell: [] for cell in cells}
    subs: dict[_Cell, list[Manifold]] = {cell: [] for cell in cells}
    records: dict[_Cell, list[dict[str, Any]]] = {cell: [] for cell in cells}
    joints: list[_Joint] = []
    for axis in range(3):
        u_axis, v_axis = (int(np.argmax(row)) for row in _TO_CUT_FRAME[axis][:2])
        for index, at in enumerate(positions[axis]):
            joint = _Joint(axis, at)
            joints.append(joint)
            lo_span = at - (positions[axis][index - 1] if index > 0 else bounds[0, axis])
            hi_stop = positions[axis][index + 1] if index + 1 < len(positions[axis]) else None
            hi_span = (hi_stop if hi_stop is not None else bounds[1, axis]) - at
            others = [range(counts[b]) if b != axis else [index] for b in range(3)]
            for ix, iy, iz in product(*others):
                lower_cell: _Cell = (ix, iy, iz)
                upper_cell = _step(lower_cell, axis, 1)
                if lower_cell not in cells or upper_cell not in cells:
                    continue
                joint.pairs += 1
                if min(lo_span, hi_span) < min_span:
                    joint.short += 1
                    continue
                # pins of a later axis keep clear of the pins and holes of earlier axes' cuts
                rectangle = None
                shrink = False
                spans = []
                for b in (u_axis, v_axis):
                    start, stop, cut_lo, cut_hi = _cell_range(
                        positions[b], lower_cell[b], float(bounds[0, b]), float(bounds[1, b])
                    )
                    if b < axis:
                        start += reach if cut_lo else 0.0
                        stop -= reach if cut_hi else 0.0
                        shrink = shrink or cut_lo or cut_hi
                    spans.append((start, stop))
                if shrink:
                    (u0, u1), (v0, v1) = spans
                    if u1 <= u0 or v1 <= v0:
                        joint.thin += 1
                        continue
                    rectangle = manifold3d.CrossSection.square((u1 - u0, v1 - v0)).translate(
                        (u0, v0)
                    )
                region = _joint_region(
                    cells[lower_cell],
                    cells[upper_cell],
                    axis=axis,
                    at=at,
                    spec=spec,
                    rectangle=rectangle,
                )
                if region.is_empty():
                    joint.thin += 1
                    continue
                points = _spread_points(region, spec.per_cut, min_gap)
                pins, holes = _pin_cutters(points, axis=axis, at=at, spec=spec)
                adds[lower_cell].extend(pins)
                subs[upper_cell].extend(holes)
                joint.pins += len(points)
                for u, v in points:
                    centre = _TO_CUT_FRAME[axis].T @ np.array([u, v, at])
                    record = {"axis": _AXES[axis], "at_mm": at, "centre_mm": centre.tolist()}
                    records[lower_cell].append({"kind": "pin", **record})
                    records[upper_cell].append({"kind": "hole", **record})
    pinned: dict[_Cell, Manifold] = {}
    for cell, manifold in cells.items():
        result = manifold
        if adds[cell]:
            result = manifold3d.Manifold.batch_boolean([result, *adds[cell]], manifold3d.OpType.Add)
        if subs[cell]:
            result = manifold3d.Manifold.batch_boolean(
                [result, *subs[cell]], manifold3d.OpType.Subtract
            )
        pinned[cell] = result
    return pinned, joints, records


def _joint_note(joint: _Joint, spec: PinSpec | None) -> str:
    if spec is None:
        return "no pins asked for"
    parts = [f"{joint.pins} pin{'s' if joint.pins != 1 else ''}"]
    if joint.thin:
        parts.append(
            f"{joint.thin} of {joint.pairs} joints too thin for a {2 * spec.hole_radius_mm:g} mm"
            f" hole with {spec.edge_margin_mm:g} mm of material around it: no pins there"
        )
    if joint.short:
        parts.append(
            f"{joint.short} of {joint.pairs} joints between pieces too short for a"
            f" {spec.hole_depth_mm:g} mm deep hole: no pins there"
        )
    return "; ".join(parts)


# --- the entry point -----------------------------------------------------------------------


def _offending_axis(
    extents: np.ndarray, counts: list[int], build_volume: tuple[float, float, float]
) -> int:
    """The axis whose one more cut would make a piece of ``extents`` fit (X if none alone)."""
    for axis in range(3):
        trial = extents.copy()
        trial[axis] *= counts[axis] / (counts[axis] + 1)
        if placement(trial, build_volume) is not None:
            return axis
    return 0


def _placement_info(fit: Placement) -> dict[str, Any]:
    return {"axes": list(fit.axes), "angle_deg": fit.angle_deg, "on_back": fit.on_back}


def split_to_fit(
    solid: Solid,
    *,
    build_volume: tuple[float, float, float] = DEFAULT_BUILD_VOLUME_MM,
    period_mm: float | None = None,
    pins: PinSpec | None = PinSpec(),
    max_pieces: int = 200,
) -> Split:
    """Cut ``solid`` into the fewest grid pieces that each fit ``build_volume``.

    Parameters
    ----------
    solid
        A closed, outward-wound mesh in mm in the print frame (X along the run).
    build_volume
        The printer's (x, y, z) build volume, mm.
    period_mm
        The motif period along X, the motif boundaries being at X = 0, period, 2 period...
        If cutting only there needs no more pieces than equal spacing, the X cuts go there.
    pins
        The pins joining neighbouring pieces, or None for plain cuts. With pins every piece
        that carries one is planned ``pins.length_mm`` shorter along the cut axis.
    max_pieces
        The most pieces allowed.

    Returns
    -------
    Split
        The pieces (closed meshes, float64 vertices, int64 faces), cuts and summary.

    Raises
    ------
    Unprintable
        If no grid of at most ``max_pieces`` pieces fits, or the build volume cannot hold even
        a thin slab of the cross-section.
    ValueError
        If an argument is invalid or ``solid`` is not a closed manifold.
    """
    if len(build_volume) != 3 or not all(
        isinstance(v, numbers.Real) and math.isfinite(v) and v > 0 for v in build_volume
    ):
        raise ValueError(f"build_volume must be three positive finite mm, got {build_volume!r}")
    volume_box = (float(build_volume[0]), float(build_volume[1]), float(build_volume[2]))
    if (
        isinstance(max_pieces, bool)
        or not isinstance(max_pieces, numbers.Integral)
        or max_pieces < 1
    ):
        raise ValueError(f"max_pieces must be an int >= 1, got {max_pieces!r}")
    max_pieces = int(max_pieces)
    if period_mm is not None and not (math.isfinite(period_mm) and period_mm > 0):
        raise ValueError(f"period_mm must be positive and finite, got {period_mm!r}")
    if pins is not None and not isinstance(pins, PinSpec):
        raise ValueError(f"pins must be a PinSpec or None, got {type(pins).__name__}")
    if len(solid.faces) == 0:
        raise ValueError(f"{solid.name} has no faces")

    manifold = to_manifold(solid)
    whole_volume = float(manifold.volume())
    if whole_volume <= 0.0:
        raise ValueError(f"{solid.name} encloses no volume")
    bounds = solid.bounds
    extents = bounds[1] - bounds[0]
    whole_fit = placement(extents, volume_box)
    if whole_fit is not None:
        whole_info = {
            "index": 1,
            "bounds_mm": bounds.tolist(),
            "cell": [0, 0, 0],
            "neighbours": [],
            "pins": [],
            "placement": _placement_info(whole_fit),
            "parts": len(manifold.decompose()),
            "volume_mm3": whole_volume,
        }
        piece = Solid(solid.vertices, solid.faces, "piece-01", whole_info)
        return Split([piece], [], (1, 1, 1), False, whole_volume, 0.0)

    reserve = pins.length_mm if pins is not None else 0.0
    plan = _plan_grid(extents, build_volume=volume_box, reserve=reserve, max_pieces=max_pieces)
    if period_mm is not None and plan.counts[0] > 1:
        motif = _motif_cuts(
            float(bounds[0, 0]),
            float(bounds[1, 0]),
            period=period_mm,
            max_len=plan.max_len,
            reserve=reserve,
        )
        if motif is not None and len(motif) + 1 <= plan.counts[0]:
            plan.counts[0] = len(motif) + 1
            plan.motif_cuts = motif

    while True:
        positions = _cut_positions(plan, bounds)
        cells = _cut_grid(manifold, positions)
        plain_volume = sum(float(m.volume()) for m in cells.values())
        records: dict[_Cell, list[dict[str, Any]]] = {c: [] for c in cells}
        joints = [_Joint(axis, at) for axis in range(3) for at in positions[axis]]
        if pins is not None:
            cells, joints, records = _add_pins(cells, positions, bounds, pins)
        fits: dict[_Cell, Placement] = {}
        misfit: np.ndarray | None = None
        for cell, piece in cells.items():
            box = np.asarray(piece.bounding_box(), dtype=np.float64)
            fit = placement(box[3:] - box[:3], volume_box)
            if fit is None:
                misfit = box[3:] - box[:3]
                break
            fits[cell] = fit
        if misfit is None:
            break
        # the box estimate was wrong: one more cut along the axis that is too long, and redo
        axis = _offending_axis(misfit, plan.counts, volume_box)
        plan.counts[axis] += 1
        if axis == 0:
            plan.motif_cuts = None
        if math.prod(plan.counts) > max_pieces:
            raise Unprintable(
                f"the pieces of a {' x '.join(str(n) for n in plan.counts)} grid still do not all"
                f" fit the build volume {' x '.join(f'{v:g}' for v in volume_box)} mm, and more"
                f" would exceed max_pieces={max_pieces}"
            )

    order = sorted(cells)
    width = max(2, len(str(len(order))))
    names = {cell: f"piece-{i + 1:0{width}d}" for i, cell in enumerate(order)}
    pieces: list[Solid] = []
    total_volume = 0.0
    for i, cell in enumerate(order):
        manifold_piece = cells[cell]
        volume = float(manifold_piece.volume())
        total_volume += volume
        box = np.asarray(manifold_piece.bounding_box(), dtype=np.float64)
        neighbours = []
        for axis in range(3):
            for step, side in ((-1, "-"), (1, "+")):
                other = _step(cell, axis, step)
                if other in names:
                    neighbours.append({"piece": names[other], "axis": _AXES[axis], "side": side})
        parts = len(manifold_piece.decompose())
        info: dict[str, Any] = {
            "index": i + 1,
            "bounds_mm": [box[:3].tolist(), box[3:].tolist()],
            "cell": list(cell),
            "neighbours": neighbours,
            "pins": records[cell],
            "placement": _placement_info(fits[cell]),
            "parts": parts,
            "volume_mm3": volume,
        }
        if parts > 1:
            info["note"] = f"disconnected: {parts} parts, printed together as one piece"
        pieces.append(from_manifold(manifold_piece, names[cell], info))

    cuts = []
    for joint in joints:
        note = _joint_note(joint, pins)
        if joint.axis == 0 and plan.motif_cuts is not None and period_mm is not None:
            multiple = round(joint.at_mm / period_mm)
            note = f"on a motif boundary (X = {multiple} x {period_mm:g} mm); {note}"
        cuts.append(
            {"axis": _AXES[joint.axis], "at_mm": joint.at_mm, "pins": joint.pins, "note": note}
        )
    return Split(
        pieces=pieces,
        cuts=cuts,
        grid=(plan.counts[0], plan.counts[1], plan.counts[2]),
        on_motif_boundaries=plan.motif_cuts is not None,
        volume_mm3=whole_volume,
        pin_volume_mm3=total_volume - plain_volume if pins is not None else 0.0,
    )
