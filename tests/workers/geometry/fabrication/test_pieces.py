"""Tests for printer-sized pieces: fewest pieces that fit, closed pieces, pins that mate."""

from __future__ import annotations

import json
import math
from typing import Any

import manifold3d
import numpy as np
import pytest

from workers.geometry.fabrication import pieces as pieces_module
from workers.geometry.fabrication.pieces import PinSpec, Split, split_to_fit
from workers.geometry.fabrication.printer import placement
from workers.geometry.fabrication.solid import (
    DEFAULT_BUILD_VOLUME_MM,
    Solid,
    Unprintable,
    from_manifold,
    to_manifold,
)

SEGMENTS = 24  # the pins' polygon (pieces._PIN_SEGMENTS)


def _box(x: float, y: float, z: float, name: str = "bar") -> Solid:
    return from_manifold(manifold3d.Manifold.cube((x, y, z)), name)


def _relief_bar(
    length: float,
    width: float,
    *,
    base: float = 20.0,
    amplitude: float = 15.0,
    period: float = 120.0,
    nx: int = 120,
    ny: int = 12,
) -> Solid:
    """A closed height-field bar: flat back on Z = 0, a sinusoid of ``period`` along X on top
    (highest mid-face), walls round the sides; (nx + 1) x (ny + 1) grid vertices top and back."""
    xs, ys = np.linspace(0.0, length, nx + 1), np.linspace(0.0, width, ny + 1)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    top = base + amplitude * 0.5 * (1 + np.sin(2 * np.pi * gx / period)) * np.sin(
        np.pi * gy / width
    )
    n = (nx + 1) * (ny + 1)
    vertices = np.vstack(
        [np.c_[gx.ravel(), gy.ravel(), top.ravel()], np.c_[gx.ravel(), gy.ravel(), np.zeros(n)]]
    )
    grid = np.arange(n).reshape(nx + 1, ny + 1)
    a, b = grid[:-1, :-1].ravel(), grid[1:, :-1].ravel()
    c, d = grid[1:, 1:].ravel(), grid[:-1, 1:].ravel()
    top_faces = np.r_[np.c_[a, b, c], np.c_[a, c, d]]
    # the boundary counter-clockwise seen from +Z, each edge a wall quad facing out
    loop = np.r_[grid[:, 0], grid[-1, 1:], grid[-2::-1, -1], grid[0, -2:0:-1]]
    p, q = loop, np.roll(loop, -1)
    walls = np.r_[np.c_[p + n, q + n, q], np.c_[p + n, q, p]]
    faces = np.vstack([top_faces, top_faces[:, ::-1] + n, walls]).astype(np.int64)
    return Solid(vertices, faces, "relief")


def _pin_volumes(spec: PinSpec) -> tuple[float, float]:
    """The volume a pin adds beyond its cut plane and its hole takes away, mm^3: a 24-gon
    inscribed in the pin's circle, one circumscribed about the hole's."""

    def inscribed(radius: float) -> float:
        return 0.5 * SEGMENTS * radius**2 * math.sin(2 * math.pi / SEGMENTS)

    radius, bevel = spec.diameter_mm / 2, spec.chamfer_mm
    # the shank, then the bevelled tip: a frustum of similar polygons
    low, high = inscribed(radius), inscribed(radius - bevel)
    tip = bevel / 3 * (low + high + math.sqrt(low * high))
    pin = low * (spec.length_mm - bevel) + tip
    hole_radius = spec.diameter_mm / 2 + spec.clearance_mm
    hole_area = SEGMENTS * hole_radius**2 * math.tan(math.pi / SEGMENTS)
    return pin, hole_area * (spec.length_mm + 0.5)


def _assert_closed_pieces(
    split: Split, build_volume: tuple[float, float, float] = DEFAULT_BUILD_VOLUME_MM
) -> None:
    for piece in split.pieces:
        manifold = to_manifold(piece)
        assert manifold.status() == manifold3d.Error.NoError
        assert manifold.genus() == 0, piece.name
        assert piece.vertices.dtype == np.float64 and piece.faces.dtype == np.int64
        assert placement(piece.extents, build_volume) is not None, piece.name


def _assert_pieces_do_not_overlap(split: Split) -> None:
    """Neighbours touch only on the cut plane: every pin sits in a hole, not in material."""
    manifolds = {piece.name: to_manifold(piece) for piece in split.pieces}
    for piece in split.pieces:
        for neighbour in piece.info["neighbours"]:
            if neighbour["side"] == "+":
                shared = manifolds[piece.name] ^ manifolds[neighbour["piece"]]
                assert shared.volume() < 1e-6, (piece.name, neighbour)


def test_a_short_bar_stays_one_piece() -> None:
    bar = _box(200, 60, 40)
    split = split_to_fit(bar)
    assert split.grid == (1, 1, 1) and split.cuts == [] and split.pin_volume_mm3 == 0.0
    assert [p.name for p in split.pieces] == ["piece-01"]
    assert split.pieces[0].info["placement"]["on_back"] is True
    assert split.volume_mm3 == pytest.approx(200 * 60 * 40)
    json.dumps(split.as_dict())


def test_a_600_mm_bar_splits_into_the_fewest_pieces_that_fit() -> None:
    # The 60 x 40 mm section stands on edge (40 mm wide on the bed, 60 mm up) and the piece
    # lies diagonally on the 250 x 210 mm bed: at 38 deg, L cos + 40 sin <= 250 and
    # L sin + 40 cos <= 210 allow L = 286.0 mm (axis aligned only 250 mm). 600 / 286 -> 3.
    angle = math.radians(38)
    longest = min(
        (250 - 40 * math.sin(angle)) / math.cos(angle),
        (210 - 40 * math.cos(angle)) / math.sin(angle),
    )
    assert 285.5 < longest < 286.5
    split = split_to_fit(_box(600, 60, 40), pins=None)
    assert split.grid == (3, 1, 1) and len(split.pieces) == 3
    assert [p.name for p in split.pieces] == ["piece-01", "piece-02", "piece-03"]
    assert [c["at_mm"] for c in split.cuts] == pytest.approx([200.0, 400.0])
    assert all(c["axis"] == "x" and c["pins"] == 0 for c in split.cuts)
    _assert_closed_pieces(split)
    total = sum(p.volume for p in split.pieces)
    assert total == pytest.approx(split.volume_mm3, rel=1e-3)
    assert split.volume_mm3 == pytest.approx(600 * 60 * 40)
    info = split.pieces[1].info
    assert info["index"] == 2 and info["cell"] == [1, 0, 0]
    assert {(n["piece"], n["side"]) for n in info["neighbours"]} == {
        ("piece-01", "-"),
        ("piece-03", "+"),
    }
    assert info["bounds_mm"][0][0] == pytest.approx(200) and info["bounds_mm"][1][0] == (
        pytest.approx(400)
    )
    json.dumps(split.as_dict())


def test_the_diagonal_fit_saves_a_piece_and_the_pin_reserve_costs_one() -> None:
    # 560 mm: two 280 mm pieces fit only diagonally (<= 286 mm); with 8 mm pins 288 > 286
    plain = split_to_fit(_box(560, 60, 40), pins=None)
    assert plain.grid == (2, 1, 1)
    assert plain.pieces[0].info["placement"]["angle_deg"] > 0
    pinned = split_to_fit(_box(560, 60, 40))
    assert pinned.grid == (3, 1, 1)
    _assert_closed_pieces(pinned)


def test_pins_mate_with_holes_and_account_for_the_volume() -> None:
    spec = PinSpec()
    bar = _box(600, 60, 40)
    plain = split_to_fit(bar, pins=None)
    split = split_to_fit(bar, pins=spec)
    assert split.grid == (3, 1, 1)
    _assert_closed_pieces(split)
    _assert_pieces_do_not_overlap(split)
    assert all(c["pins"] == 2 for c in split.cuts)
    total = sum(p.volume for p in split.pieces)
    assert total - split.volume_mm3 == pytest.approx(split.pin_volume_mm3, rel=1e-3)
    pin, hole = _pin_volumes(spec)
    assert split.pin_volume_mm3 == pytest.approx(4 * (pin - hole), rel=1e-3)
    # the first piece only gains pins, the last only loses holes, the middle both
    gains = [p.volume - q.volume for p, q in zip(split.pieces, plain.pieces, strict=True)]
    assert gains == pytest.approx([2 * pin, 2 * (pin - hole), -2 * hole], rel=1e-3)
    # the pins protrude into the next piece by their length
    assert split.pieces[0].bounds[1, 0] == pytest.approx(200 + spec.length_mm)
    for lower, upper, cut in zip(split.pieces, split.pieces[1:], split.cuts, strict=False):
        pins = [r for r in lower.info["pins"] if r["kind"] == "pin" and r["at_mm"] == cut["at_mm"]]
        holes = [r for r in upper.info["pins"] if r["kind"] == "hole"]
        assert len(pins) == 2
        assert sorted(map(tuple, (r["centre_mm"] for r in pins))) == sorted(
            map(tuple, (r["centre_mm"] for r in holes if r["at_mm"] == cut["at_mm"]))
        )
        # far apart, and with the edge margin to the 60 x 40 face's sides
        a, b = (np.array(r["centre_mm"]) for r in pins)
        assert np.linalg.norm(a - b) > 40
        inset = spec.hole_radius_mm + spec.edge_margin_mm - 1e-6
        for centre in (a, b):
            assert inset <= centre[1] <= 60 - inset and inset <= centre[2] <= 40 - inset


def test_a_relief_bar_cuts_on_motif_boundaries_with_pins_inside_the_material() -> None:
    spec = PinSpec()
    relief = _relief_bar(1000, 60, period=120)
    split = split_to_fit(relief, period_mm=120.0)
    assert split.on_motif_boundaries
    assert split.grid == (4, 1, 1)  # as many as equal spacing: 1000 / (286 - 8) -> 4
    # half a millimetre short of each boundary, clear of a run's seam faces
    assert [c["at_mm"] for c in split.cuts] == pytest.approx([239.5, 479.5, 719.5])
    assert all(c["at_mm"] % 120.0 == pytest.approx(119.5) for c in split.cuts)
    assert all("motif boundary" in c["note"] for c in split.cuts)
    _assert_closed_pieces(split)
    _assert_pieces_do_not_overlap(split)
    total = sum(p.volume for p in split.pieces)
    assert total - split.volume_mm3 == pytest.approx(split.pin_volume_mm3, rel=1e-3)
    # every pin added and every hole removed its whole volume: none breaks out of the surface
    pin, hole = _pin_volumes(spec)
    pins = sum(c["pins"] for c in split.cuts)
    assert pins == 6
    assert split.pin_volume_mm3 == pytest.approx(pins * (pin - hole), rel=1e-3)
    plain = split_to_fit(relief, period_mm=120.0, pins=None)
    assert plain.on_motif_boundaries
    assert sum(p.volume for p in plain.pieces) == pytest.approx(plain.volume_mm3, rel=1e-3)
    # without a period, equal spacing
    equal = split_to_fit(relief, pins=None)
    assert not equal.on_motif_boundaries
    assert [c["at_mm"] for c in equal.cuts] == pytest.approx([250.0, 500.0, 750.0])


def test_motif_boundaries_are_not_used_when_they_cost_a_piece() -> None:
    # motifs of 200 mm: a 278 mm piece holds one motif only, 5 pieces instead of 4
    split = split_to_fit(_box(1000, 60, 40), period_mm=200.0)
    assert not split.on_motif_boundaries and split.grid == (4, 1, 1)


def test_a_wide_cross_section_gets_y_and_z_cuts() -> None:
    # 300 x 300 mm: no cell of one or two cuts lies in 250 x 210 x 210 but as a thin slab,
    # four 158 x 158 mm cells (with pin room) do, each run 400 / 2 -> 2 pieces of 208 mm
    split = split_to_fit(_box(400, 300, 300))
    assert split.grid == (2, 2, 2) and len(split.pieces) == 8
    assert {c["axis"] for c in split.cuts} == {"x", "y", "z"}
    assert all(c["pins"] == 8 for c in split.cuts)  # 2 pins on each of the 4 joints per plane
    _assert_closed_pieces(split)
    _assert_pieces_do_not_overlap(split)
    total = sum(p.volume for p in split.pieces)
    assert total - split.volume_mm3 == pytest.approx(split.pin_volume_mm3, rel=1e-3)
    pin, hole = _pin_volumes(PinSpec())
    assert split.pin_volume_mm3 == pytest.approx(24 * (pin - hole), rel=1e-3)
    assert [p.info["cell"] for p in split.pieces][:2] == [[0, 0, 0], [0, 0, 1]]
    assert all(len(p.info["neighbours"]) == 3 for p in split.pieces)


def test_a_disconnected_piece_stays_one_piece_and_says_so() -> None:
    prongs = (
        manifold3d.Manifold.cube((600, 20, 40))
        + manifold3d.Manifold.cube((600, 20, 40)).translate((0, 40, 0))
        + manifold3d.Manifold.cube((20, 60, 40))
    )
    split = split_to_fit(from_manifold(prongs, "fork"))
    assert split.grid == (3, 1, 1)
    assert [p.info["parts"] for p in split.pieces] == [1, 2, 2]
    assert "disconnected" in split.pieces[2].info["note"]
    # the farthest pair of pin sites falls one in each prong
    assert all(c["pins"] == 2 for c in split.cuts)
    sites = [r["centre_mm"][1] for r in split.pieces[0].info["pins"]]
    assert min(sites) < 20 and max(sites) > 40
    _assert_pieces_do_not_overlap(split)


def test_a_thin_cut_face_gets_no_pins_and_a_note() -> None:
    # 600 x 60 x 8 mm: the face inset by 2.7 + 3 mm from each side leaves no room
    split = split_to_fit(_box(600, 60, 8))
    assert split.cuts and all(c["pins"] == 0 for c in split.cuts)
    assert all("too thin" in c["note"] for c in split.cuts)
    assert split.pin_volume_mm3 == pytest.approx(0.0, abs=1e-6)


def test_a_tiny_build_volume_is_unprintable() -> None:
    with pytest.raises(
        Unprintable,
        match=r"5 x 5 x 5 mm cannot hold even a thin slab of the "
        r"60 x 40 mm cross-section",
    ):
        split_to_fit(_box(600, 60, 40), build_volume=(5.0, 5.0, 5.0))


def test_too_many_pieces_is_unprintable() -> None:
    with pytest.raises(Unprintable, match=r"needs at least 3 pieces .*max_pieces=2"):
        split_to_fit(_box(600, 60, 40), max_pieces=2)


def test_a_piece_that_does_not_fit_after_cutting_gets_another_cut(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # a plan that overestimates the longest piece: the real pieces are checked and recut
    monkeypatch.setattr(
        pieces_module, "_plan_grid", lambda *a, **k: pieces_module._Plan([2, 1, 1], 400.0)
    )
    split = split_to_fit(_box(600, 60, 40), pins=None)
    assert split.grid == (3, 1, 1)
    _assert_closed_pieces(split)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"build_volume": (250.0, 0.0, 210.0)},
        {"build_volume": (250.0, math.inf, 210.0)},
        {"build_volume": (250.0, 210.0)},
        {"max_pieces": 0},
        {"period_mm": -1.0},
    ],
)
def test_bad_arguments_are_value_errors(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ValueError) as raised:
        split_to_fit(_box(600, 60, 40), **kwargs)
    assert not isinstance(raised.value, Unprintable)


def test_bad_pin_specs_are_value_errors() -> None:
    with pytest.raises(ValueError, match="diameter_mm"):
        PinSpec(diameter_mm=0.0)
    with pytest.raises(ValueError, match="per_cut"):
        PinSpec(per_cut=0)
