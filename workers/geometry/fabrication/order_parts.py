"""What a fabrication order is made of: the order and its source, the parts it yields, and
the steps every product shares (the motif solid from a scan or a segmentation, fitting a
solid to the printer, validating a part). The products themselves are in
:mod:`workers.geometry.fabrication.products`, :func:`~workers.geometry.fabrication.orders.fabricate`
runs one."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from workers.geometry.fabrication.estimates import PrinterSettings, print_estimate
from workers.geometry.fabrication.pieces import PinSpec, split_to_fit
from workers.geometry.fabrication.printer import placement
from workers.geometry.fabrication.solid import DEFAULT_BUILD_VOLUME_MM, Solid, Unprintable

if TYPE_CHECKING:
    from workers.geometry.fabrication.validation import Validation

__all__ = [
    "Order",
    "OrderResult",
    "Part",
    "SourceSurface",
    "closed_scan",
    "fit_printer",
    "motif_solid",
    "needs_period",
    "split_pieces",
    "totals",
    "validated_part",
]

#: A whole scan (no segmentation) is trimmed this fraction of its length inside each end.
_END_TRIM = 0.01


@dataclass(frozen=True)
class SourceSurface:
    """What the order is made from, in scan units: a scan's surface, and when it came from a
    segmentation, the motif's axis and cutting planes.

    Attributes
    ----------
    vertices : (n, 3) float
        The surface's vertices, scan units.
    faces : (m, 3) int
        Its triangles, indices into ``vertices``.
    mm_per_unit : float, default 1.0
        Scan units to millimetres.
    axis : (3,) float, optional
        The motif's translation (run) axis; estimated from the surface when None.
    between : (float, float), optional
        The two cutting planes' positions along ``axis`` (``vertices @ axis``, scan units);
        their distance is the motif's period.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §4.1:
       the motif segmentation that yields the axis and the two cutting planes.
    """

    vertices: np.ndarray
    faces: np.ndarray
    mm_per_unit: float = 1.0
    axis: np.ndarray | None = None
    between: tuple[float, float] | None = None  # the two planes' positions along the axis


@dataclass(frozen=True)
class Order:
    """What to make and how: a product of :data:`~workers.geometry.fabrication.products.PRODUCTS`
    and its parameters (those a product does not use are ignored).

    Attributes
    ----------
    product : str
        A registered product name (``motif``, ``run``, ``pieces``, ``mould``, ``profile``);
        anything else raises ``ValueError``.
    thickness_mm : float, default 5.0
        Material behind the deepest point of the relief.
    length_mm : float, optional
        A run's length (``run``, ``pieces``); a run defaults to one period.
    phase_mm : float, default 0.0
        Where in the motif a run starts.
    corner_angle_deg, corner_leg_mm : float, optional
        Add a corner piece between two runs at this wall angle, with legs this long.
    order_length_mm : float, optional
        Length of moulding to replace, for the workflow comparison.
    build_volume_mm : (float, float, float), default DEFAULT_BUILD_VOLUME_MM
        The printer's build volume (x, y, z), mm.
    pins : bool, optional
        Registration pins between pieces; None means on for ``pieces`` only.
    wall_mm : float, default 10.0
        Silicone around the master (``mould``).
    mould_box : bool, default False
        Also print the open box the silicone is poured in.
    mould_parts : int, default 1
        ``2``: the silicone negative in two halves split at a parting plane, with keys
        (:func:`~workers.geometry.fabrication.mould.two_part_mould`), for undercut ornament.
    pin_clearance_mm, pin_chamfer_mm : float, default 0.2, 0.5
        The pins' fit: how much wider in radius a hole is than its pin, and the bevel of
        the pin's tip.
    box_wall_mm : float, default 3.0
        That box's wall thickness.
    profile : tuple of (float, float), optional
        A running-mould profile as (y, z) mm points (``profile``); else cut from the scan.
    profile_at : float, default 0.5
        Where along the axis (fraction of the extent) the scan's profile is cut.
    profile_thickness_mm : float, default 3.0
        The profile plate's thickness.
    profile_margin_mm : float, optional
        The plate's mounting margin (default from :func:`profile_plate`).
    printer : PrinterSettings
        The FDM printer and slicer profile of the print estimates.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5:
       direct fabrication of ornaments, digital fabrication of moulds and running-mould
       profiles, the three workflows the products cover.
    """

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
    mould_parts: int = 1  # 2: a two-part mould with a parting plane and keys
    pin_clearance_mm: float = 0.2  # a pin's hole is this much wider in radius than the pin
    pin_chamfer_mm: float = 0.5  # the pin's tip is bevelled this far
    box_wall_mm: float = 3.0
    profile: tuple[tuple[float, float], ...] | None = None  # (y, z) mm, for product profile
    profile_at: float = 0.5  # where along the axis to cut the scan's profile
    profile_thickness_mm: float = 3.0
    profile_margin_mm: float | None = None
    printer: PrinterSettings = field(default_factory=PrinterSettings)

    def __post_init__(self) -> None:
        from workers.geometry.fabrication.products import PRODUCTS

        if self.product not in PRODUCTS:
            raise ValueError(f"product must be one of {', '.join(PRODUCTS)}, not {self.product!r}")
        if self.mould_parts not in (1, 2):
            raise ValueError(f"mould_parts must be 1 or 2, not {self.mould_parts!r}")
        self.pin_spec()  # the pin fields' own checks

    def pin_spec(self) -> PinSpec:
        """The pins this order asks for."""
        return PinSpec(clearance_mm=self.pin_clearance_mm, chamfer_mm=self.pin_chamfer_mm)


@dataclass(frozen=True)
class Part:
    """One file of the order: ``role`` is ``print`` (goes on the printer) or ``cast`` (the
    silicone negative, poured not printed; still a valid solid).

    ``validation`` is the solid's :class:`Validation`; ``estimate`` the
    :meth:`PrintEstimate.as_dict` of a printed part, None for a cast one.
    """

    solid: Solid
    role: str
    validation: Validation
    estimate: dict[str, Any] | None


@dataclass(frozen=True)
class OrderResult:
    """What :func:`~workers.geometry.fabrication.orders.fabricate` returns: the validated
    ``parts`` and a JSON-friendly ``summary`` (the product's entries, the workflow
    comparison when there is a period, and :func:`totals`)."""

    parts: list[Part]
    summary: dict[str, Any]


def closed_scan(source: SourceSurface) -> Solid | None:
    """The scan itself when it is already a closed solid (a running mould, a scanned cast),
    in mm, resting on its lowest corner; None for an open relief surface.

    The scan is scaled to mm and its coincident vertices merged (trimesh's processing); it
    counts as closed when watertight and consistently wound, and is turned outwards if its
    volume is negative. Its bounding box's lower corner is moved to the origin.

    Parameters
    ----------
    source : SourceSurface
        ``vertices`` (n, 3) float in scan units, ``faces`` (m, 3) int, ``mm_per_unit``.

    Returns
    -------
    Solid or None
        Named ``solid``, ``info`` ``{"closed_scan": True}``; None when the scan is open or
        inconsistently wound.

    References
    ----------
    .. [1] None (a check): closedness and winding as trimesh's ``is_watertight`` and
       ``is_winding_consistent`` decide them.
    """
    import trimesh

    mesh = trimesh.Trimesh(source.vertices * source.mm_per_unit, source.faces, process=True)
    if not mesh.is_watertight or not mesh.is_winding_consistent:
        return None
    if mesh.volume < 0:
        mesh.invert()
    vertices = np.asarray(mesh.vertices) - np.asarray(mesh.vertices).min(axis=0)
    return Solid(vertices, np.asarray(mesh.faces, dtype=np.int64), "solid", {"closed_scan": True})


def motif_solid(source: SourceSurface, order: Order) -> tuple[Solid, float | None]:
    """The printable solid an order starts from, and the motif's period when it has one.

    A whole scan (no cutting planes) that is already closed is used as it is
    (:func:`closed_scan`). Otherwise the surface is closed by :func:`relief_solid` along
    ``source.axis`` (estimated by :func:`workers.geometry.segmentation.extrusion_axis` when
    None), ``order.thickness_mm`` thick: between the segmentation's two cutting planes
    (named ``motif``), or for a whole scan between planes 1 % of its length inside each end,
    so its ragged ends close as flat walls (named ``relief``).

    Parameters
    ----------
    source : SourceSurface
        The surface, ``vertices`` (n, 3) float and ``faces`` (m, 3) int in scan units.
    order : Order
        Only ``thickness_mm`` is used.

    Returns
    -------
    solid : Solid
        In mm, in the print frame (or the closed scan as it lies).
    period_mm : float or None
        The distance of the cutting planes in mm for a segmented motif; None for a whole
        scan, whose length is not a period.

    Raises
    ------
    Unprintable
        When the surface cannot be closed (see :func:`relief_solid`).
    ValueError
        For malformed arrays or parameters.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the detected translational motifs processed "into watertight 3D meshes which could
       be fabricated"; §4.1 for the motif's two cutting planes.
    """
    closed = closed_scan(source) if source.between is None else None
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
    motif = _closed_motif(source, order, np.asarray(axis, dtype=np.float64), between)
    return motif, motif.info["period_mm"] if source.between is not None else None


def _closed_motif(
    source: SourceSurface, order: Order, axis: np.ndarray, between: tuple[float, float]
) -> Solid:
    """The surface closed the first way that gives a solid with no self-intersection: a
    closed model's slab capped at its planes; the scan's own triangles with walls and a back
    (``relief_solid``); else its front resampled as a height field (``heightfield_solid``).
    ``info["front"]`` says which, ``info["rebuilt_because"]`` why the scan's own did not do."""
    from workers.geometry.fabrication.rebuild import capped_slab, heightfield_solid
    from workers.geometry.fabrication.relief import relief_solid  # trimesh: when used
    from workers.geometry.fabrication.validation import validate  # numba: when used

    name = "motif" if source.between is not None else "relief"
    if source.between is not None:
        capped = capped_slab(
            source.vertices, source.faces, axis=axis, between=between,
            mm_per_unit=source.mm_per_unit, name=name,
        )  # fmt: skip
        if capped is not None:
            return capped
    try:
        motif = relief_solid(
            source.vertices,
            source.faces,
            axis=axis,
            between=between,
            thickness_mm=order.thickness_mm,
            mm_per_unit=source.mm_per_unit,
            name=name,
        )
        problems = [
            p for p in validate(motif, build_volume=order.build_volume_mm).problems
            if "build volume" not in p  # pieces come later
        ]  # fmt: skip
        if not problems:
            motif.info["front"] = "the scan's own triangles"
            return motif
        reason = "; ".join(problems)
    except Unprintable as refused:
        reason = str(refused)
    try:
        return heightfield_solid(
            source.vertices, source.faces, axis=axis, between=between,
            thickness_mm=order.thickness_mm, mm_per_unit=source.mm_per_unit, name=name,
            reason=reason,
        )  # fmt: skip
    except Unprintable as also:
        raise Unprintable(
            f"{reason}; resampled as a height field: {also}. To try: segment again with "
            "another anchor (a cut elsewhere in the motif), a larger thickness_mm, or order "
            "from the whole scan (source scan_id)"
        ) from also


def needs_period(period: float | None, product: str) -> float:
    """``period``, or ``Unprintable`` when a product that repeats a motif has none.

    Parameters
    ----------
    period : float or None
        The motif's period, mm (None when ordered from a whole scan).
    product : str
        The product (or part, e.g. ``corner``) asking, named in the message.

    Returns
    -------
    float
        ``period``.

    Raises
    ------
    Unprintable
        If ``period`` is None.

    References
    ----------
    .. [1] None (a check): a run repeats the motif by its period, which only a
       segmentation gives (seed 000 §4.1, §5.1).
    """
    if period is None:
        raise Unprintable(
            f"a {product} repeats a motif: order it from a segmentation (a motif with its "
            "period), not from a whole scan"
        )
    return period


def split_pieces(solid: Solid, order: Order, *, period: float | None, pins: bool) -> list[Solid]:
    """``solid`` cut into pieces that fit ``order.build_volume_mm`` (:func:`split_to_fit`).

    A solid that fits already comes back whole, as one piece named ``piece-01``.

    Parameters
    ----------
    solid : Solid
        A closed, outward-wound mesh in mm in the print frame (``vertices`` (n, 3) float64,
        ``faces`` (m, 3) int64).
    order : Order
        Only ``build_volume_mm`` is used.
    period : float or None
        The motif period, mm, so that X cuts may fall on motif boundaries.
    pins : bool
        Join the pieces with the order's :class:`PinSpec` pins.

    Returns
    -------
    list of Solid
        The pieces, ``piece-01``, ``piece-02``... in grid order.

    Raises
    ------
    Unprintable
        If no grid of pieces fits the build volume.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the meshes "had to be broken into pieces for fabrication since the real scale of the
       moulds do not fit into our FDM 3D printer working volume".
    .. [2] L. Luo, I. Baran, S. Rusinkiewicz and W. Matusik, "Chopper: Partitioning Models
       into 3D-Printable Parts", ACM Transactions on Graphics 31(6), 2012: the idea, here
       with axis-aligned planar cuts (see :mod:`workers.geometry.fabrication.pieces`).
    """
    split = split_to_fit(
        solid,
        build_volume=order.build_volume_mm,
        period_mm=period,
        pins=order.pin_spec() if pins else None,
    )
    return split.pieces


def fit_printer(solid: Solid, order: Order, *, period: float | None, pins: bool) -> list[Solid]:
    """``solid`` as it is when it fits the printer, else its pieces (named after it).

    Parameters
    ----------
    solid : Solid
        A closed, outward-wound mesh in mm in the print frame (``vertices`` (n, 3) float64,
        ``faces`` (m, 3) int64).
    order : Order
        Only ``build_volume_mm`` is used.
    period : float or None
        The motif period, mm, for cuts on motif boundaries.
    pins : bool
        Join the pieces with registration pins.

    Returns
    -------
    list of Solid
        ``[solid]`` when some placement fits the build volume; else the pieces of
        :func:`split_pieces`, named ``<solid.name>-piece-01``... with ``info["of"]`` naming
        ``solid``.

    Raises
    ------
    Unprintable
        If no grid of pieces fits the build volume.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1
       and §5.2: meshes too large for the printer's working volume broken into pieces.
    """
    if placement(solid.extents, order.build_volume_mm) is not None:
        return [solid]
    return [
        Solid(p.vertices, p.faces, f"{solid.name}-{p.name}", {**p.info, "of": solid.name})
        for p in split_pieces(solid, order, period=period, pins=pins)
    ]


def validated_part(solid: Solid, role: str, order: Order) -> Part:
    """``solid`` as a :class:`Part` of the order, once it passes :func:`validate`.

    A ``cast`` part (poured, not printed) is not held to the build volume; a ``print`` part
    also gets its :func:`print_estimate` on ``order.printer``.

    Parameters
    ----------
    solid : Solid
        ``vertices`` (n, 3) float64 mm, ``faces`` (m, 3) int64.
    role : str
        ``print`` or ``cast``.
    order : Order
        ``build_volume_mm`` and ``printer`` are used.

    Returns
    -------
    Part
        The solid, its role, its :class:`Validation` and, for a printed part, the estimate
        as a dict (else None).

    Raises
    ------
    Unprintable
        If a check fails; the message lists the problems.
    ValueError
        If the solid's arrays are malformed.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       watertight meshes "which could be fabricated".
    """
    from workers.geometry.fabrication.validation import validate  # numba: when used

    check = validate(solid, build_volume=order.build_volume_mm)
    if role == "cast":  # the silicone is poured, so the printer's size does not bind it
        problems = [p for p in check.problems if "build volume" not in p]
    else:
        problems = check.problems
    if problems:
        raise Unprintable(f"{solid.name} failed validation: {'; '.join(problems)}")
    estimate = print_estimate(solid, order.printer).as_dict() if role == "print" else None
    return Part(solid, role, check, estimate)


def totals(parts: list[Part]) -> dict[str, Any]:
    """The order's printing totals over its ``print`` parts that carry an estimate.

    Parameters
    ----------
    parts : list of Part

    Returns
    -------
    dict
        ``printed_pieces`` (int), ``print_hours`` (rounded to 0.01) and
        ``printed_material_g`` (rounded to 0.1).

    References
    ----------
    .. [1] None (bookkeeping): sums of :func:`print_estimate`; seed 000 §5.3 compares the
       workflows by such times and materials.
    """
    printed = [p for p in parts if p.role == "print" and p.estimate]
    return {
        "printed_pieces": len(printed),
        "print_hours": round(sum(p.estimate["hours"] for p in printed if p.estimate), 2),
        "printed_material_g": round(
            sum(p.estimate["material_g"] for p in printed if p.estimate), 1
        ),
    }
