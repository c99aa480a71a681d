"""Digital fabrication of moulds (seed 000 §5.1): the silicone negative of a printed master,
and the open box the silicone is poured in ("the printed part ... encased in a box without a
top").

The master lies on its flat back on the box floor and silicone is poured over it, so the
negative is the box's inside minus the master: open where the master's back was. Turned
over, that opening is the pour face for the plaster, whose free surface becomes the cast's
flat back.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from workers.geometry.fabrication.solid import Solid, Unprintable, from_manifold, to_manifold

if TYPE_CHECKING:
    from manifold3d import Manifold

__all__ = ["casting_mould", "mould_box", "two_part_mould"]

#: The negative's pour face stops this far above the master's back, so the kernel never
#: meets two coplanar faces there; a plaster cast's back is screeded flat anyway.
_POUR_FACE_OFFSET_MM = 0.05


#: The crest of a relief: its vertices within this share of its depth from the top.
_CREST_SHARE = 0.02
#: Keys: cones in the side walls, two a side, their base radius this share of the wall; they
#: sink this far (mm) into the half they stand on, so the union is not coplanar.
_KEY_SHARE, _KEY_SINK_MM = 0.3, 0.5


def _check_positive(**values: float) -> None:
    for key, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{key} must be positive, not {value}")


def _negative(master: Solid, wall_mm: float) -> tuple[Manifold, float]:
    """The block around ``master`` (on its back) minus the master, and the cavity's volume."""
    _check_positive(wall_mm=wall_mm)
    import manifold3d

    low, high = master.bounds
    if low[2] < -1e-6:
        raise Unprintable("the master must lie on its back (Z >= 0) to be moulded")
    size = high - low
    block = manifold3d.Manifold.cube(
        (
            float(size[0] + 2 * wall_mm),
            float(size[1] + 2 * wall_mm),
            float(high[2] + wall_mm - _POUR_FACE_OFFSET_MM),
        )
    ).translate((float(low[0] - wall_mm), float(low[1] - wall_mm), _POUR_FACE_OFFSET_MM))
    negative = block - to_manifold(master)
    cavity = block.volume() - negative.volume()
    if cavity <= 0:
        raise Unprintable("the master leaves no cavity in the mould")
    return negative, cavity


def casting_mould(master: Solid, *, wall_mm: float = 10.0, name: str = "mould") -> Solid:
    """The silicone negative of ``master`` (a closed solid lying on its back, Z = 0).

    A block ``wall_mm`` larger than the master on every side but the back, minus the master,
    turned over so that the cavity opens upwards (the pour face on top, at the block's
    highest Z). Watertight: the cavity is part of the block's one closed surface. The block
    starts 0.05 mm above the master's back, so the cavity's opening is a plane cut just
    above it, never coplanar with it; the result rests on Z = 0.

    Parameters
    ----------
    master : Solid
        The printed master, a closed, outward-wound mesh in mm in the print frame, its flat
        back on Z = 0 (``vertices`` (n, 3) float64, ``faces`` (m, 3) int64).
    wall_mm : float, default 10.0
        Silicone around the master on every side but the back, mm (positive).
    name : str, default "mould"
        The solid's name.

    Returns
    -------
    Solid
        ``info``: ``wall_mm``, ``cavity_mm3`` (the plaster one cast takes), ``silicone_mm3``,
        ``pour_face`` (``"+Z"``).

    Raises
    ------
    ValueError
        If ``wall_mm`` is not positive and finite, or the master is not a closed manifold.
    Unprintable
        If the master reaches below Z = 0 or leaves no cavity in the block.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       "a silicone mould was produced by pouring silicone into the printed part which had
       been encased in a box without a top", and wet plaster was then poured on the mould.
    .. [2] Manifold (E. Lalish et al., the manifold3d library): the Boolean difference of
       the block and the master.
    """
    negative, cavity = _negative(master, wall_mm)
    # turn it over (half a turn about X), so the cavity opens upwards, then rest it on Z = 0
    negative = negative.rotate((180.0, 0.0, 0.0))
    box = negative.bounding_box()
    negative = negative.translate((-box[0], -box[1], -box[2]))
    return from_manifold(
        negative,
        name,
        {
            "wall_mm": wall_mm,
            "cavity_mm3": cavity,
            "silicone_mm3": negative.volume(),
            "pour_face": "+Z",
        },
    )


def mould_box(
    master: Solid, *, wall_mm: float = 10.0, box_wall_mm: float = 3.0, name: str = "mould-box"
) -> Solid:
    """The open-topped box the silicone is poured in around ``master``: its inside is the
    block of :func:`casting_mould`, its walls and floor ``box_wall_mm`` thick.

    The box's corner is at the origin, not placed around the master: it is printed on its
    own.

    Parameters
    ----------
    master : Solid
        The printed master (``vertices`` (n, 3) float64 mm, ``faces`` (m, 3) int64); only
        its bounding box is used.
    wall_mm : float, default 10.0
        Silicone around the master, mm (positive): the inside is the master's footprint
        plus ``2 wall_mm`` and its height plus ``wall_mm``.
    box_wall_mm : float, default 3.0
        Thickness of the box's walls and floor, mm (positive).
    name : str, default "mould-box"
        The solid's name.

    Returns
    -------
    Solid
        ``info``: ``inside_mm`` (x, y, z), ``box_wall_mm``.

    Raises
    ------
    ValueError
        If ``wall_mm`` or ``box_wall_mm`` is not positive and finite.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       the printed part "encased in a box without a top" for the silicone to be poured.
    .. [2] Manifold (E. Lalish et al., the manifold3d library): the box as the Boolean
       difference of two cubes.
    """
    _check_positive(wall_mm=wall_mm, box_wall_mm=box_wall_mm)
    import manifold3d

    low, high = master.bounds
    inside = (
        float(high[0] - low[0] + 2 * wall_mm),
        float(high[1] - low[1] + 2 * wall_mm),
        float(high[2] + wall_mm),
    )
    outer = manifold3d.Manifold.cube(
        (inside[0] + 2 * box_wall_mm, inside[1] + 2 * box_wall_mm, inside[2] + box_wall_mm)
    )
    # the hollow overshoots the rim so the top is open, not a skin of zero thickness
    hollow = manifold3d.Manifold.cube((inside[0], inside[1], inside[2] + 1.0)).translate(
        (box_wall_mm, box_wall_mm, box_wall_mm)
    )
    return from_manifold(
        outer - hollow, name, {"inside_mm": list(inside), "box_wall_mm": box_wall_mm}
    )


def two_part_mould(
    master: Solid, *, wall_mm: float = 10.0, name: str = "mould"
) -> tuple[Solid, Solid]:
    """The silicone negative of ``master`` in two halves, for ornament whose undercuts hold
    a cast in one block.

    The block of :func:`casting_mould` (master on its back, silicone ``wall_mm`` around it)
    is split by a parting plane across the moulding's face (normal +Y, up the face) through
    the crest of the relief, the level up the face where it stands highest. Each half then
    pulls away from the cast up or down the face, so an overhang on either side of the crest
    lets go, which a one-piece mould pulled straight off would tear. Four conical keys stand
    on the lower half's parting face in the side walls, beyond the master's ends, and the
    upper half has the matching sockets, so the halves register when clamped (the second
    half is poured against the first: key and socket fit exactly). The back stays open as
    the pour face.

    Parameters
    ----------
    master : Solid
        The printed master, closed and outward-wound, mm, its flat back on Z = 0.
    wall_mm : float, default 10.0
        Silicone around the master on every side but the back, mm (positive).
    name : str, default "mould"
        The halves are ``<name>-lower`` and ``<name>-upper``.

    Returns
    -------
    (Solid, Solid)
        The half below the parting plane and the half above it, in the master's frame.
        ``info`` of both: ``parting_y_mm`` (in the master's frame), ``keys``, ``wall_mm``,
        ``cavity_mm3`` (the whole cavity, the plaster one cast takes), ``silicone_mm3``
        (both halves) and ``half``.

    Raises
    ------
    ValueError
        If ``wall_mm`` is not positive, or the master is not a closed manifold.
    Unprintable
        If the master reaches below Z = 0 or leaves no cavity.

    References
    ----------
    .. [1] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §5.1:
       silicone moulds of printed masters. The parting plane through the crest and the
       registration keys are the usual practice for two-part moulds (this module's design).
    """
    import manifold3d

    negative, cavity = _negative(master, wall_mm)
    low, high = master.bounds
    crest = master.vertices[:, 2] >= high[2] - _CREST_SHARE * (high[2] - low[2])
    parting = float(np.median(master.vertices[crest, 1]))
    # keep the plane off the block's own faces (a crest at the very edge of the face)
    parting = float(
        np.clip(parting, low[1] + 0.1 * (high[1] - low[1]), high[1] - 0.1 * (high[1] - low[1]))
    )
    upper, lower = negative.split_by_plane((0.0, 1.0, 0.0), parting)
    radius = _KEY_SHARE * wall_mm
    top = float(high[2] + wall_mm)
    keys = []
    for x in (low[0] - wall_mm / 2, high[0] + wall_mm / 2):
        for z in (top / 3, 2 * top / 3):
            cone = manifold3d.Manifold.cylinder(radius + _KEY_SINK_MM, radius, 0.0, quality=32)
            # the cone's axis turned from +Z to +Y, its base sunk into the lower half
            cone = cone.rotate((-90.0, 0.0, 0.0))
            keys.append(cone.translate((float(x), parting - _KEY_SINK_MM, float(z))))
    studs = manifold3d.Manifold.batch_boolean(keys, manifold3d.OpType.Add)
    lower, upper = lower + studs, upper - studs
    info = {
        "wall_mm": wall_mm, "parting_y_mm": parting, "keys": len(keys),
        "cavity_mm3": cavity, "silicone_mm3": lower.volume() + upper.volume(),
    }  # fmt: skip
    return (
        from_manifold(lower, f"{name}-lower", info | {"half": "lower"}),
        from_manifold(upper, f"{name}-upper", info | {"half": "upper"}),
    )
