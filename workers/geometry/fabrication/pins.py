"""Registration pins across the cuts between printer-sized pieces: the pin's spec, where
on a cut face a pin may stand, and the pins and holes added to and taken from the pieces.

A pin grows from the lower piece (lower along the cut axis) across the cut plane into a
matching, slightly larger blind hole in the higher piece, so the pieces register when glued.
Pins are only put where the cut face, inset by the hole radius and an edge margin, still has
material over the whole depth of the joint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product
from typing import TYPE_CHECKING, Any

import numpy as np

from .piece_grid import _AXES, _Cell, _step

if TYPE_CHECKING:
    from manifold3d import CrossSection, Manifold

__all__ = ["PinSpec"]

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

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the printed workpieces "were then pasted together"; the pins register them for that
       (the pins themselves are this project's, not the paper's).
    """

    diameter_mm: float = 5.0
    length_mm: float = 8.0
    clearance_mm: float = 0.2
    edge_margin_mm: float = 3.0
    per_cut: int = 2
    #: the pin's tip is bevelled this far (along and in), so it finds its hole
    chamfer_mm: float = 0.5

    def __post_init__(self) -> None:
        for name in ("diameter_mm", "length_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"PinSpec.{name} must be positive and finite, got {value!r}")
        if not (
            math.isfinite(self.chamfer_mm)
            and 0 <= self.chamfer_mm < min(self.length_mm, self.diameter_mm / 2)
        ):
            raise ValueError(
                "PinSpec.chamfer_mm must be >= 0 and less than the pin's length and radius, "
                f"got {self.chamfer_mm!r}"
            )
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
        """The hole's radius: the pin's plus the clearance.

        Returns
        -------
        float
            ``diameter_mm / 2 + clearance_mm``, mm.

        References
        ----------
        .. [1] None (the pin geometry of this module).
        """
        return self.diameter_mm / 2.0 + self.clearance_mm

    @property
    def hole_depth_mm(self) -> float:
        """The hole's depth: the pin's length and room for glue and sag.

        Returns
        -------
        float
            ``length_mm + 0.5``, mm.

        References
        ----------
        .. [1] None (the pin geometry of this module).
        """
        return self.length_mm + _HOLE_EXTRA_MM


# --- pins ----------------------------------------------------------------------------------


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
        radius, bevel = spec.diameter_mm / 2.0, spec.chamfer_mm
        pin = manifold3d.Manifold.cylinder(
            overlap + spec.length_mm - bevel, radius, quality=_PIN_SEGMENTS
        )
        if bevel > 0:  # the bevelled tip: a frustum on the shank (overlapping, not coplanar)
            tip = manifold3d.Manifold.cylinder(
                bevel + 0.01, radius, radius - bevel, quality=_PIN_SEGMENTS
            ).translate([0.0, 0.0, overlap + spec.length_mm - bevel - 0.01])
            pin = pin + tip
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
