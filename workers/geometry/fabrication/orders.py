"""One fabrication order, from a source surface to the validated solids a workshop prints or
casts: the layer a job calls (seed 000 §5: direct fabrication of ornaments, or digital
fabrication of moulds, and running-mould profiles).

Every solid offered is validated (watertight, consistently wound, positive volume, no
self-intersection, the kernel's status, fits the build volume); one that would not fit is
split into pieces first, so every file prints as it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workers.geometry.fabrication.estimates import (
    PLASTER_DENSITY_G_CM3,
    SILICONE_DENSITY_G_CM3,
    PrinterSettings,
    cast_material,
    print_estimate,
)
from workers.geometry.fabrication.mould import casting_mould, mould_box
from workers.geometry.fabrication.pieces import PinSpec, max_run_length, run_count, split_to_fit
from workers.geometry.fabrication.printer import placement
from workers.geometry.fabrication.profile import profile_from_scan, profile_plate
from workers.geometry.fabrication.relief import relief_solid
from workers.geometry.fabrication.solid import DEFAULT_BUILD_VOLUME_MM, Solid, Unprintable
from workers.geometry.fabrication.tiling import corner_piece, tiled_run
from workers.geometry.fabrication.validation import Validation, validate

__all__ = ["PRODUCTS", "Order", "OrderResult", "Part", "SourceSurface", "fabricate"]

PRODUCTS = ("motif", "run", "pieces", "mould", "profile")

#: A whole scan (no segmentation) is trimmed this fraction of its length inside each end.
_END_TRIM = 0.01


@dataclass(frozen=True)
class SourceSurface:
    """What the order is made from, in scan units: a scan's surface, and when it came from a
    segmentation, the motif's axis and cutting planes."""

    vertices: np.ndarray
    faces: np.ndarray
    mm_per_unit: float = 1.0
    axis: np.ndarray | None = None
    between: tuple[float, float] | None = None  # the two planes' positions along the axis


@dataclass(frozen=True)
class Order:
    product: str
    thickness_mm: float = 5.0  # behind the deepest point of the relief
    length_mm: float | None = None  # a run's length (run, pieces)
    phase_mm: float = 0.0
    corner_angle_deg: float | None = None  # add a corner piece between two runs
    corner_leg_mm: float | None = None
    order_length_mm: float | None = None  # moulding to replace, for the workflow comparison
    build_volume_mm: tuple[float, float, float] = DEFAULT_BUILD_VOLUME_MM
    pins: bool | None = None  # registration pins between pieces (default: on for pieces)
    wall_mm: float = 10.0  # silicone around the master
    mould_box: bool = False
    box_wall_mm: float = 3.0
    profile: tuple[tuple[float, float], ...] | None = None  # (y, z) mm, for product profile
    profile_at: float = 0.5  # where along the axis to cut the scan's profile
    profile_thickness_mm: float = 3.0
    profile_margin_mm: float | None = None
    printer: PrinterSettings = field(default_factory=PrinterSettings)

    def __post_init__(self) -> None:
        if self.product not in PRODUCTS:
            raise ValueError(f"product must be one of {', '.join(PRODUCTS)}, not {self.product!r}")


@dataclass(frozen=True)
class Part:
    """One file of the order: ``role`` is ``print`` (goes on the printer) or ``cast`` (the
    silicone negative, poured not printed; still a valid solid)."""

    solid: Solid
    role: str
    validation: Validation
    estimate: dict[str, Any] | None


@dataclass(frozen=True)
class OrderResult:
    parts: list[Part]
    summary: dict[str, Any]


def _closed_scan(source: SourceSurface) -> Solid | None:
    """The scan itself when it is already a closed solid (a running mould, a scanned cast),
    in mm, resting on its lowest corner; None for an open relief surface."""
    import trimesh

    mesh = trimesh.Trimesh(source.vertices * source.mm_per_unit, source.faces, process=True)
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        return None
    if mesh.volume < 0:
        mesh.invert()
    vertices = np.asarray(mesh.vertices) - np.asarray(mesh.vertices).min(axis=0)
    return Solid(vertices, np.asarray(mesh.faces, dtype=np.int64), "solid", {"closed_scan": True})


def _motif(source: SourceSurface, order: Order) -> tuple[Solid, float | None]:
    closed = _closed_scan(source) if source.between is None else None
    if closed is not None:
        return closed, None
    if source.axis is None:
        from workers.geometry.segmentation import extrusion_axis

        axis = extrusion_axis(source.vertices, source.faces)[0]
    else:
        axis = source.axis
    between = source.between
    if between is None:
        # a whole scan: trim its (often ragged) ends flat, a hair inside, so they close as
        # planar walls; the length is not a period
        along = source.vertices @ (np.asarray(axis) / np.linalg.norm(axis))
        margin = _END_TRIM * float(np.ptp(along))
        between = (float(along.min()) + margin, float(along.max()) - margin)
    motif = relief_solid(
        source.vertices,
        source.faces,
        axis=axis,
        between=between,
        thickness_mm=order.thickness_mm,
        mm_per_unit=source.mm_per_unit,
        name="motif" if source.between is not None else "relief",
    )
    return motif, motif.info["period_mm"] if source.between is not None else None


def _needs_period(period: float | None, product: str) -> float:
    if period is None:
        raise Unprintable(
            f"a {product} repeats a motif: order it from a segmentation (a motif with its "
            "period), not from a whole scan"
        )
    return period


def _split(solid: Solid, order: Order, *, period: float | None, pins: bool) -> list[Solid]:
    split = split_to_fit(
        solid,
        build_volume=order.build_volume_mm,
        period_mm=period,
        pins=PinSpec() if pins else None,
    )
    return split.pieces


def _fit(solid: Solid, order: Order, *, period: float | None, pins: bool) -> list[Solid]:
    """``solid`` as it is when it fits the printer, else its pieces (named after it)."""
    if placement(solid.extents, order.build_volume_mm) is not None:
        return [solid]
    return [
        Solid(p.vertices, p.faces, f"{solid.name}-{p.name}", {**p.info, "of": solid.name})
        for p in _split(solid, order, period=period, pins=pins)
    ]


def _part(solid: Solid, role: str, order: Order) -> Part:
    check = validate(solid, build_volume=order.build_volume_mm)
    if role == "cast":  # the silicone is poured, so the printer's size does not bind it
        problems = [p for p in check.problems if "build volume" not in p]
    else:
        problems = check.problems
    if problems:
        raise Unprintable(f"{solid.name} failed validation: {'; '.join(problems)}")
    estimate = print_estimate(solid, order.printer).as_dict() if role == "print" else None
    return Part(solid, role, check, estimate)


def compare_workflows(
    motif: Solid,
    period_mm: float,
    order_length_mm: float,
    order: Order,
    *,
    mould: Solid,
    master_pieces: list[Solid],
) -> dict[str, Any]:
    """Direct printing of the ornament vs. a printed master cast in silicone moulds (seed 000
    §5.3), for ``order_length_mm`` of moulding: pieces, print hours and material.

    Direct: the whole length printed; its piece count from the longest piece of this
    cross-section that fits the printer, its hours and material scaled from the motif's
    estimate (a run is the motif repeated). Moulds: one master motif printed
    (``master_pieces``: the motif as it fits the printer, with pins), one silicone mould
    (``mould``), and one plaster cast per motif of the length."""
    motifs_needed = math.ceil(order_length_mm / period_mm - 1e-9)
    motif_estimate = print_estimate(motif, order.printer)
    longest = max_run_length(motif.extents[1], motif.extents[2], order.build_volume_mm)
    direct_pieces = run_count(order_length_mm, longest, PinSpec().length_mm)
    repeats = order_length_mm / period_mm
    master = [print_estimate(p, order.printer) for p in master_pieces]
    master_hours = sum(e.hours for e in master)
    master_grams = sum(e.material_g for e in master)
    cavity = float(mould.info["cavity_mm3"])
    return {
        "order_length_mm": order_length_mm,
        "motifs": motifs_needed,
        "direct": {
            "pieces": direct_pieces,
            "print_hours": round(motif_estimate.hours * repeats, 2),
            "printed_material_g": round(motif_estimate.material_g * repeats, 1),
            "note": "every length printed; joints every piece",
        },
        "moulds": {
            "printed_pieces": len(master_pieces),
            "print_hours": round(master_hours, 2),
            "printed_material_g": round(master_grams, 1),
            "silicone_g": round(
                cast_material(float(mould.info["silicone_mm3"]), SILICONE_DENSITY_G_CM3), 1
            ),
            "casts": motifs_needed,
            "plaster_g": round(motifs_needed * cast_material(cavity, PLASTER_DENSITY_G_CM3), 1),
            "note": "one master printed and moulded; plaster cast once per motif",
        },
    }


def fabricate(source: SourceSurface, order: Order) -> OrderResult:
    """Make ``order`` from ``source``: the validated parts and a JSON-friendly summary.

    Raises
    ------
    Unprintable
        When the order cannot be made into printable files (the reason in the message).
    """
    product = order.product
    pins = order.pins if order.pins is not None else product == "pieces"
    parts: list[Part] = []
    summary: dict[str, Any] = {"product": product}
    if product == "profile":
        if order.profile is not None:
            points = np.asarray(order.profile, dtype=np.float64)
            summary["profile_from"] = "the given polyline"
        else:
            points = profile_from_scan(
                source.vertices,
                source.faces,
                axis=source.axis,
                at=order.profile_at,
                mm_per_unit=source.mm_per_unit,
            )
            summary["profile_from"] = f"the scan, cut at {order.profile_at:.2f} of its length"
        plate = profile_plate(
            points, thickness_mm=order.profile_thickness_mm, margin_mm=order.profile_margin_mm
        )
        parts += [_part(p, "print", order) for p in _fit(plate, order, period=None, pins=False)]
        summary["profile_points"] = np.round(points, 3).tolist()
        return OrderResult(parts, summary | _totals(parts))

    if product == "run" and source.between is None:
        _needs_period(None, product)
    motif, period = _motif(source, order)
    summary["period_mm"] = period
    summary["motif_size_mm"] = [round(float(v), 3) for v in motif.extents]
    master: list[Solid] | None = None  # the motif as printed with pins, when made anyway
    if product == "motif":
        pieces = _fit(motif, order, period=period, pins=pins)
        parts += [_part(p, "print", order) for p in pieces]
        master = pieces if pins or len(pieces) == 1 else None
    elif product in ("run", "pieces"):
        whole = motif
        if order.length_mm is not None or product == "run":
            repeat = _needs_period(period, product)
            length = order.length_mm if order.length_mm is not None else repeat
            whole = tiled_run(motif, repeat, length, phase_mm=order.phase_mm)
            summary["run"] = {k: whole.info[k] for k in ("length_mm", "repeats", "copies")}
        # a run is split only when it must; pieces are what was asked for, so always split
        pieces = (
            _fit(whole, order, period=period, pins=pins)
            if product == "run"
            else _split(whole, order, period=period, pins=pins)
        )
        parts += [_part(p, "print", order) for p in pieces]
        if order.corner_angle_deg is not None:
            corner = corner_piece(
                motif,
                _needs_period(period, "corner"),
                angle_deg=order.corner_angle_deg,
                leg_mm=order.corner_leg_mm,
            )
            parts += [_part(p, "print", order) for p in _fit(corner, order, period=None, pins=pins)]
            summary["corner"] = {k: corner.info[k] for k in ("angle_deg", "leg_mm", "turn_deg")}
    elif product == "mould":
        negative = casting_mould(motif, wall_mm=order.wall_mm)
        master = _fit(motif, order, period=period, pins=True)
        parts += [_part(p, "print", order) for p in master]
        parts.append(_part(negative, "cast", order))
        if order.mould_box:
            box = mould_box(motif, wall_mm=order.wall_mm, box_wall_mm=order.box_wall_mm)
            parts += [_part(p, "print", order) for p in _fit(box, order, period=None, pins=False)]
        summary["mould"] = {
            k: round(float(negative.info[k]), 1) for k in ("cavity_mm3", "silicone_mm3")
        }
    if period is not None:
        length = order.order_length_mm or order.length_mm or period
        mould = next((p.solid for p in parts if p.role == "cast"), None) or casting_mould(
            motif, wall_mm=order.wall_mm
        )
        if master is None:
            master = _fit(motif, order, period=period, pins=True)
        summary["workflows"] = compare_workflows(
            motif, period, length, order, mould=mould, master_pieces=master
        )
    return OrderResult(parts, summary | _totals(parts))


def _totals(parts: list[Part]) -> dict[str, Any]:
    printed = [p for p in parts if p.role == "print" and p.estimate]
    return {
        "printed_pieces": len(printed),
        "print_hours": round(sum(p.estimate["hours"] for p in printed if p.estimate), 2),
        "printed_material_g": round(
            sum(p.estimate["material_g"] for p in printed if p.estimate), 1
        ),
    }
