"""The registry of fabrication products: the one place a product is added.

A :class:`Product` is a name the API accepts (``FabricationRequest.product``), whether it
needs a motif's period (checked before the job is queued, by ``service.fabrication``), and
the function that makes its parts (:func:`workers.geometry.fabrication.orders.fabricate`
calls it). Adding a product is one function and one :func:`register_product` call; its
parameters, if new, are fields of :class:`~workers.geometry.fabrication.order_parts.Order`
and of ``service.fabrication.schemas.FabricationParameters`` (a test ties the two).

The five products of seed 000 §5: a motif, a run, a run in printer-sized pieces, a master
with its silicone mould, and a running-mould profile.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workers.geometry.fabrication.mould import casting_mould, mould_box, two_part_mould
from workers.geometry.fabrication.order_parts import (
    Order,
    Part,
    SourceSurface,
    fit_printer,
    motif_solid,
    needs_period,
    split_pieces,
    validated_part,
)
from workers.geometry.fabrication.profile import profile_from_scan, profile_plate
from workers.geometry.fabrication.solid import Solid
from workers.geometry.fabrication.tiling import corner_piece, tiled_run
from workers.geometry.registry import Registry

__all__ = ["PRODUCTS", "Made", "Product", "register_product"]


@dataclass
class Made:
    """What a product's function returns: its parts and summary entries; for products cut
    from a motif, the motif and its period (the workflow comparison needs them) and the
    motif as printed with pins when it was made anyway.

    References
    ----------
    .. [1] None (bookkeeping): what :func:`workers.geometry.fabrication.orders.fabricate`
       reads from a product.
    """

    parts: list[Part]
    summary: dict[str, Any] = field(default_factory=dict)
    motif: Solid | None = None
    period_mm: float | None = None
    master: list[Solid] | None = None


@dataclass(frozen=True)
class Product:
    """A registered product: its API ``name``, ``make`` (the function that makes its parts),
    a one-line ``summary``, and whether it ``needs_period`` (repeats a motif, so it must be
    ordered from a segmentation).

    References
    ----------
    .. [1] None (a registry entry); products are registered as in
       :mod:`workers.geometry.registry`.
    """

    name: str
    make: Callable[[SourceSurface, Order], Made]
    summary: str
    needs_period: bool = False  # repeats a motif: must be ordered from a segmentation
    pins_by_default: bool = False  # registration pins where cut, unless the order says


PRODUCTS: Registry[Product] = Registry("product")


def register_product(product: Product) -> Product:
    """Add ``product`` to :data:`PRODUCTS` under its name.

    Parameters
    ----------
    product : Product

    Returns
    -------
    Product
        ``product`` (registering the same one again is a no-op).

    Raises
    ------
    ValueError
        If another product is already registered under that name.

    References
    ----------
    .. [1] None (bookkeeping); products are registered as in
       :mod:`workers.geometry.registry`.
    """
    return PRODUCTS.add(product.name, product)


def _pins(order: Order) -> bool:
    return order.pins if order.pins is not None else PRODUCTS[order.product].pins_by_default


def _motif_made(source: SourceSurface, order: Order) -> Made:
    motif, period = motif_solid(source, order)
    return Made(
        [],
        {
            "period_mm": period,
            "motif_size_mm": [round(float(v), 3) for v in motif.extents],
            # how the front was closed, and why the scan's own triangles would not do
            "front": motif.info.get("front"),
            **{k: motif.info[k] for k in ("front_cell_mm", "rebuilt_because") if motif.info.get(k)},
        },
        motif,
        period,
    )


def make_motif(source: SourceSurface, order: Order) -> Made:
    """The motif (or a whole relief scan) as one solid, in pieces if it does not fit.

    Pins join the pieces only when ``order.pins`` asks for them. The pieces (or the whole
    solid) are also kept as the master for the workflow comparison when they carry pins or
    are one piece.

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units, with
        a segmented motif's axis and cutting planes when it has them.
    order : Order
        ``thickness_mm``, ``pins``, ``build_volume_mm`` and ``printer`` are used.

    Returns
    -------
    Made
        The validated ``print`` parts; summary ``period_mm`` and ``motif_size_mm``; the
        motif and its period (None for a whole scan).

    Raises
    ------
    Unprintable
        If the surface cannot be closed, split to fit, or validated.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.2:
       direct fabrication, a translational motif "broken into smaller pieces for
       fabrication" and printed.
    """
    made = _motif_made(source, order)
    assert made.motif is not None
    pins = _pins(order)
    pieces = fit_printer(made.motif, order, period=made.period_mm, pins=pins)
    made.parts += [validated_part(p, "print", order) for p in pieces]
    made.master = pieces if pins or len(pieces) == 1 else None
    return made


def _run_or_pieces(source: SourceSurface, order: Order, *, run: bool) -> Made:
    """A run always repeats the motif and is split only when it must; pieces repeat it only
    when given a length and are always split."""
    if run and source.between is None:
        needs_period(None, order.product)
    made = _motif_made(source, order)
    motif, period, pins = made.motif, made.period_mm, _pins(order)
    assert motif is not None
    whole = motif
    if order.length_mm is not None or run:
        repeat = needs_period(period, order.product)
        length = order.length_mm if order.length_mm is not None else repeat
        whole = tiled_run(motif, repeat, length, phase_mm=order.phase_mm)
        made.summary["run"] = {k: whole.info[k] for k in ("length_mm", "repeats", "copies")}
    pieces = (
        fit_printer(whole, order, period=period, pins=pins)
        if run
        else split_pieces(whole, order, period=period, pins=pins)
    )
    made.parts += [validated_part(p, "print", order) for p in pieces]
    if order.corner_angle_deg is not None:
        corner = corner_piece(
            motif,
            needs_period(period, "corner"),
            angle_deg=order.corner_angle_deg,
            leg_mm=order.corner_leg_mm,
        )
        made.parts += [
            validated_part(p, "print", order)
            for p in fit_printer(corner, order, period=None, pins=pins)
        ]
        made.summary["corner"] = {k: corner.info[k] for k in ("angle_deg", "leg_mm", "turn_deg")}
    return made


def make_run(source: SourceSurface, order: Order) -> Made:
    """The motif repeated to a length (one period by default), in pieces only if needed.

    With ``order.corner_angle_deg`` a corner piece (:func:`corner_piece`) is added.

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units, with
        a segmented motif's axis and cutting planes when it has them.
    order : Order
        ``length_mm``, ``phase_mm``, ``corner_angle_deg``, ``corner_leg_mm``, ``pins`` and
        the printing fields are used.

    Returns
    -------
    Made
        The validated ``print`` parts; summary ``period_mm``, ``motif_size_mm``, ``run``
        (``length_mm``, ``repeats``, ``copies``) and ``corner`` when one was made.

    Raises
    ------
    Unprintable
        If the source has no period (a whole scan), or a step fails.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5:
       the cornice filled in with repeated translational motifs, and motifs connected at an
       angle for the bay window's corners (§5.1, §5.2).
    """
    return _run_or_pieces(source, order, run=True)


def make_pieces(source: SourceSurface, order: Order) -> Made:
    """The motif, or a run of it, always cut into printer-sized pieces with pins.

    A run is made when ``order.length_mm`` is given (it then needs a period); pins are on
    unless ``order.pins`` is False; a solid that fits whole is the one piece ``piece-01``.
    With ``order.corner_angle_deg`` a corner piece is added.

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units, with
        a segmented motif's axis and cutting planes when it has them.
    order : Order
        ``length_mm``, ``phase_mm``, ``corner_angle_deg``, ``corner_leg_mm``, ``pins`` and
        the printing fields are used.

    Returns
    -------
    Made
        The validated ``print`` pieces; summary ``period_mm``, ``motif_size_mm``, and
        ``run`` and ``corner`` when made.

    Raises
    ------
    Unprintable
        If a run or corner is asked for without a period, or a step fails.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.2:
       motifs "broken into smaller pieces for fabrication", printed and assembled by hand.
    .. [2] L. Luo, I. Baran, S. Rusinkiewicz and W. Matusik, "Chopper: Partitioning Models
       into 3D-Printable Parts", ACM Transactions on Graphics 31(6), 2012 (see
       :func:`split_to_fit`).
    """
    return _run_or_pieces(source, order, run=False)


def make_mould(source: SourceSurface, order: Order) -> Made:
    """A printed master (with pins where it is cut) and the silicone negative to cast.

    With ``order.mould_box`` the open box the silicone is poured in is printed too.

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units, with
        a segmented motif's axis and cutting planes when it has them.
    order : Order
        ``thickness_mm``, ``wall_mm``, ``mould_box``, ``box_wall_mm`` and the printing
        fields are used.

    Returns
    -------
    Made
        The master's ``print`` parts, the negative as a ``cast`` part, the box's ``print``
        parts if asked for; summary ``period_mm``, ``motif_size_mm`` and ``mould``
        (``cavity_mm3``, ``silicone_mm3``); the master kept for the workflow comparison.

    Raises
    ------
    Unprintable
        If the motif cannot be closed, moulded, split or validated.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       digital fabrication of moulds, a printed translational motif encased in a box
       without a top and silicone poured over it, plaster then cast in the mould.
    """
    made = _motif_made(source, order)
    motif = made.motif
    assert motif is not None
    made.master = fit_printer(motif, order, period=made.period_mm, pins=True)
    made.parts += [validated_part(p, "print", order) for p in made.master]
    if order.mould_parts == 2:
        halves = two_part_mould(motif, wall_mm=order.wall_mm)
        made.parts += [validated_part(half, "cast", order) for half in halves]
        negative = halves[0]
    else:
        negative = casting_mould(motif, wall_mm=order.wall_mm)
        made.parts.append(validated_part(negative, "cast", order))
    if order.mould_box:
        box = mould_box(motif, wall_mm=order.wall_mm, box_wall_mm=order.box_wall_mm)
        made.parts += [
            validated_part(p, "print", order)
            for p in fit_printer(box, order, period=None, pins=False)
        ]
    made.summary["mould"] = {
        k: round(float(negative.info[k]), 1) for k in ("cavity_mm3", "silicone_mm3")
    } | {"parts": order.mould_parts}
    if order.mould_parts == 2:
        made.summary["mould"]["parting_y_mm"] = round(float(negative.info["parting_y_mm"]), 2)
    return made


def make_profile(source: SourceSurface, order: Order) -> Made:
    """A running-mould profile plate: a given (y, z) polyline, or the scan cut across.

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units, with
        a segmented motif's axis and cutting planes when it has them.
    order : Order
        ``profile``, ``profile_at``, ``profile_thickness_mm``, ``profile_margin_mm`` and
        the printing fields are used.

    Returns
    -------
    Made
        The plate's validated ``print`` parts; summary ``profile_from`` and
        ``profile_points`` (the (y, z) mm points used, rounded to 0.001); no motif.

    Raises
    ------
    Unprintable
        If the profile cannot make a plate (see :func:`profile_plate`) or a part fails.
    ValueError
        If the scan cannot be cut into a profile (see :func:`profile_from_scan`).

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the running profile as a polygonal path from the scan or described by the user,
       "extruded in order to provide thickness to the mould" (Fig. 12).
    """
    summary: dict[str, Any] = {}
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
    parts = [
        validated_part(p, "print", order)
        for p in fit_printer(plate, order, period=None, pins=False)
    ]
    summary["profile_points"] = np.round(points, 3).tolist()
    return Made(parts, summary)


register_product(Product("motif", make_motif, "one motif (or a whole relief), printable"))
register_product(Product("run", make_run, "the motif repeated to a length", needs_period=True))
register_product(
    Product(
        "pieces",
        make_pieces,
        "a motif or run in printer-sized pieces, pinned",
        pins_by_default=True,
    )
)
register_product(Product("mould", make_mould, "a printed master and its silicone mould"))
register_product(Product("profile", make_profile, "a running-mould profile plate"))
