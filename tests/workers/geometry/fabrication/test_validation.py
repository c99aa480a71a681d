"""Tests for workers.geometry.fabrication: the self-intersection test, validation of a solid,
and print and casting estimates."""

from __future__ import annotations

import json
import math
from collections.abc import Sequence

import numpy as np
import pytest
import trimesh

from workers.geometry.fabrication.estimates import (
    PLASTER_DENSITY_G_CM3,
    SILICONE_DENSITY_G_CM3,
    PrinterSettings,
    cast_material,
    print_estimate,
)
from workers.geometry.fabrication.intersections import self_intersecting_pairs
from workers.geometry.fabrication.printer import placement
from workers.geometry.fabrication.solid import Solid, from_manifold, to_manifold
from workers.geometry.fabrication.validation import (
    SELF_INTERSECTION_LIMIT,
    Validation,
    validate,
)


def _box(
    extents: tuple[float, float, float], shift: tuple[float, float, float] = (0, 0, 0)
) -> Solid:
    box = trimesh.creation.box(extents=extents)
    box.apply_translation(shift)
    return Solid(np.asarray(box.vertices), np.asarray(box.faces, dtype=np.int64), "box")


def _sphere(
    subdivisions: int, radius: float, shift: tuple[float, float, float] = (0, 0, 0)
) -> Solid:
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return Solid(
        np.asarray(sphere.vertices) + shift, np.asarray(sphere.faces, dtype=np.int64), "sphere"
    )


def _concatenated(*solids: Solid) -> Solid:
    """One mesh of several solids, not unioned: where they overlap, their faces cross."""
    offsets = np.cumsum([0] + [len(solid.vertices) for solid in solids[:-1]])
    return Solid(
        np.concatenate([solid.vertices for solid in solids]),
        np.concatenate(
            [solid.faces + offset for solid, offset in zip(solids, offsets, strict=True)]
        ),
        "together",
    )


def _two_triangles(first: Sequence[Sequence[float]], second: Sequence[Sequence[float]]) -> int:
    vertices = np.array([*first, *second], dtype=np.float64)
    return len(self_intersecting_pairs(vertices, np.array([[0, 1, 2], [3, 4, 5]])))


# --------------------------------------------------------------------------- intersections

_FLAT = [(0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 4.0, 0.0)]


@pytest.mark.parametrize(
    ("second", "crossing"),
    [
        ([(1, 1, -1), (1, 1, 1), (2, 2, 1)], True),  # through the inside
        ([(0.1, 0.1, -1), (0.1, 0.1, 1), (-3, -3, 0)], True),  # through a corner's tip
        ([(1, 1, 0), (5, 1, 0), (1, 5, 0)], True),  # coplanar, overlapping
        (_FLAT, True),  # the same triangle twice
        ([(0, 0, 1e-12), (4, 0, 1e-12), (0, 4, 1e-12)], True),  # coplanar up to rounding
        ([(0.5, 1, 0), (2, 1, 0), (1, 1, 3)], True),  # an edge lying across the face
        ([(1, 1, 0), (1, 1, 2), (2, 1, 2)], False),  # a vertex touching the face
        ([(4, 0, 0), (0, 4, 0), (2, 2, 3)], False),  # hinged on a common edge line
        ([(4, 0, 0), (0, 4, 0), (4, 4, 0)], False),  # coplanar, meeting along an edge
        ([(4, 0, 0), (8, 0, 0), (4, 4, 0)], False),  # coplanar, meeting at a corner
        ([(0, 0, 1), (4, 0, 1), (0, 4, 1)], False),  # parallel, apart
        ([(4.001, 0.001, -1), (4.001, 0.001, 1), (5, 5, 0)], False),  # just past the edge
    ],
)
def test_two_triangles_cross_only_when_one_passes_through_the_other(second, crossing) -> None:
    assert _two_triangles(_FLAT, second) == int(crossing)
    far = (1e5, -2e5, 3e5)  # the same far from the origin: coordinates are centred
    moved = [tuple(np.add(point, far)) for point in _FLAT]
    assert _two_triangles(moved, [tuple(np.add(point, far)) for point in second]) == int(crossing)


def test_faces_sharing_a_vertex_are_not_tested() -> None:
    # the second triangle passes through the first, but they share vertex 0
    vertices = np.array([(0, 0, 0), (4, 0, 0), (0, 4, 0), (2, 2, -1), (2, 2, 1)], dtype=float)
    assert len(self_intersecting_pairs(vertices, np.array([[0, 1, 2], [0, 3, 4]]))) == 0
    assert len(self_intersecting_pairs(vertices, np.array([[0, 1, 2], [1, 3, 4]]))) == 0


def test_closed_meshes_do_not_intersect_themselves() -> None:
    sphere = _sphere(5, 30.0)
    assert self_intersecting_pairs(sphere.vertices, sphere.faces).shape == (0, 2)
    # mixed face sizes: a finely meshed sphere fused to a box of large faces
    fused = from_manifold(to_manifold(_sphere(5, 30.0)) + to_manifold(_box((80, 20, 20))), "f")
    assert self_intersecting_pairs(fused.vertices, fused.faces).shape == (0, 2)


def test_overlapping_spheres_are_found_and_the_search_stops_at_the_limit() -> None:
    together = _concatenated(_sphere(4, 10.0), _sphere(4, 10.0, (8.0, 3.0, 0.0)))
    pairs = self_intersecting_pairs(together.vertices, together.faces, limit=10_000)
    first = len(_sphere(4, 10.0).faces)
    # every pair has one face of each sphere, and lies on both spheres' intersection circle
    assert len(pairs) > 50
    assert pairs.dtype == np.int64 and (pairs[:, 0] < first).all() and (pairs[:, 1] >= first).all()
    assert (np.diff(pairs[:, 0]) >= 0).all()
    capped = self_intersecting_pairs(together.vertices, together.faces, limit=7)
    assert capped.shape == (7, 2)
    assert {tuple(pair) for pair in capped} <= {tuple(pair) for pair in pairs}


def test_the_grid_finds_what_testing_every_pair_finds() -> None:
    """A soup of random triangles of very different sizes (grid and tree both used) against
    the same exact test run on all pairs."""
    rng = np.random.default_rng(7)
    count = 200
    sizes = np.exp(rng.uniform(np.log(0.05), np.log(6.0), (count, 1, 1)))
    corners = rng.uniform(0, 10, (count, 1, 3)) + rng.normal(0, 0.5, (count, 3, 3)) * sizes
    vertices = corners.reshape(-1, 3)
    faces = np.arange(3 * count).reshape(-1, 3)
    found = {tuple(pair) for pair in self_intersecting_pairs(vertices, faces, limit=10**6)}
    brute = set()
    for i in range(count):
        for j in range(i + 1, count):
            pair = self_intersecting_pairs(vertices, faces[[i, j]])
            if len(pair):
                brute.add((i, j))
    assert len(brute) > 20
    assert found == brute


def test_bad_input_is_refused() -> None:
    vertices, faces = np.zeros((3, 3)), np.array([[0, 1, 2]])
    with pytest.raises(ValueError, match="limit"):
        self_intersecting_pairs(vertices, faces, limit=0)
    with pytest.raises(ValueError, match="does not exist"):
        self_intersecting_pairs(vertices, np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match=r"\(m, 3\)"):
        self_intersecting_pairs(vertices, np.array([0, 1, 2]))


# --------------------------------------------------------------------------- validation


def test_a_closed_box_is_printable() -> None:
    result = validate(_box((10.0, 10.0, 10.0)))
    assert result.printable and result.problems == []
    assert result.watertight and result.consistently_wound
    assert abs(result.volume_mm3 - 1000.0) < 1e-9
    assert result.self_intersections == 0 and result.kernel_status == "NoError"
    assert result.size_mm == (10.0, 10.0, 10.0)
    assert result.placement == {"axes": [0, 1, 2], "angle_deg": 0.0, "on_back": True}
    assert json.loads(json.dumps(result.as_dict()))["printable"] is True


def test_a_box_with_a_face_missing_is_open() -> None:
    box = _box((10.0, 10.0, 10.0))
    result = validate(Solid(box.vertices, box.faces[1:], "open"))
    assert not result.watertight and not result.printable
    assert result.open_edges == 3
    assert "3 open edges" in result.problems
    assert result.kernel_status != "NoError"


def test_a_box_with_a_face_flipped_is_not_consistently_wound() -> None:
    box = _box((10.0, 10.0, 10.0))
    faces = box.faces.copy()
    faces[0] = faces[0, ::-1]
    result = validate(Solid(box.vertices, faces, "flipped"))
    assert result.watertight  # every edge still has two faces
    assert not result.consistently_wound and not result.printable
    assert result.misoriented_edges == 3
    assert any("same direction" in problem for problem in result.problems)


def test_an_inside_out_box_has_a_negative_volume() -> None:
    box = _box((10.0, 10.0, 10.0))
    result = validate(Solid(box.vertices, box.faces[:, ::-1], "inside out"))
    assert result.consistently_wound and result.volume_mm3 == pytest.approx(-1000.0)
    assert not result.printable
    assert any("negative" in problem for problem in result.problems)


def test_a_degenerate_face_is_not_watertight() -> None:
    box = _box((10.0, 10.0, 10.0))
    vertices = np.vstack([box.vertices, [[5.0, 5.0, 5.0]]])
    faces = np.vstack([box.faces, [[0, 8, 8]]])
    result = validate(Solid(vertices, faces, "sliver"))
    assert result.degenerate_faces == 1 and not result.watertight


def test_interpenetrating_boxes_intersect_until_they_are_unioned() -> None:
    first, second = _box((20.0, 20.0, 20.0)), _box((20.0, 20.0, 20.0), (10.0, 10.0, 10.0))
    together = validate(_concatenated(first, second))
    assert together.self_intersections > 0 and not together.printable
    assert f"{together.self_intersections} pairs of faces intersect" in together.problems
    union = from_manifold(to_manifold(first) + to_manifold(second), "union")
    result = validate(union)
    assert result.self_intersections == 0 and result.printable
    assert result.volume_mm3 == pytest.approx(2 * 8000.0 - 1000.0)


def test_many_intersections_are_counted_up_to_the_limit() -> None:
    together = _concatenated(_sphere(4, 10.0), _sphere(4, 10.0, (5.0, 0.0, 0.0)))
    result = validate(together)
    assert result.self_intersections == SELF_INTERSECTION_LIMIT
    assert f"{SELF_INTERSECTION_LIMIT} or more pairs of faces intersect" in result.problems


def test_a_300_mm_piece_fits_diagonally_and_a_400_mm_one_does_not() -> None:
    long = validate(_box((300.0, 20.0, 20.0)))
    expected = placement(np.array([300.0, 20.0, 20.0]), (250.0, 210.0, 210.0))
    assert expected is not None and expected.angle_deg > 0  # 300 mm exceeds the bed's 250
    assert long.fits and long.printable
    assert long.placement == {
        "axes": list(expected.axes),
        "angle_deg": expected.angle_deg,
        "on_back": expected.on_back,
    }
    too_long = validate(_box((48.0, 400.0, 20.0)))
    assert not too_long.fits and too_long.placement is None and not too_long.printable
    assert too_long.problems == [
        "48.0 x 400.0 x 20.0 mm does not fit a 250 x 210 x 210 mm build volume in any orientation"
    ]
    # on a bigger printer it does
    assert validate(_box((48.0, 400.0, 20.0)), build_volume=(500.0, 500.0, 500.0)).fits


def test_as_dict_is_plain_json() -> None:
    result = validate(_box((48.0, 400.0, 20.0)))
    data = result.as_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["size_mm"] == [48.0, 400.0, 20.0] and data["problems"] == result.problems
    assert set(data) >= {name for name in Validation.__dataclass_fields__}


def test_validate_refuses_malformed_solids() -> None:
    box = _box((10.0, 10.0, 10.0))
    with pytest.raises(ValueError, match="does not exist"):
        validate(Solid(box.vertices, box.faces + 1, "shifted"))
    with pytest.raises(ValueError, match="build volume"):
        validate(box, build_volume=(250.0, 0.0, 210.0))
    with pytest.raises(ValueError, match="finite"):
        validate(Solid(np.full((8, 3), np.nan), box.faces, "nan"))


# --------------------------------------------------------------------------- estimates


def test_the_print_estimate_grows_with_volume_and_infill() -> None:
    small, large = _box((20.0, 20.0, 20.0)), _box((40.0, 40.0, 40.0))
    assert print_estimate(large).hours > print_estimate(small).hours
    assert print_estimate(large).material_g > print_estimate(small).material_g
    sparse = print_estimate(large, PrinterSettings(infill=0.1))
    dense = print_estimate(large, PrinterSettings(infill=0.5))
    assert dense.material_cm3 > sparse.material_cm3 and dense.hours > sparse.hours
    solid = print_estimate(large, PrinterSettings(infill=1.0))
    assert solid.material_cm3 == pytest.approx(large.volume / 1000.0)


def test_the_print_estimate_follows_its_model() -> None:
    cube = _box((40.0, 40.0, 40.0))
    printer = PrinterSettings()
    estimate = print_estimate(cube, printer)
    shells = 6 * 40.0**2 * printer.perimeters * printer.line_width_mm
    skins = 2 * 40.0**2 * printer.top_bottom_mm
    extruded = shells + skins + printer.infill * (40.0**3 - shells - skins)
    assert estimate.material_cm3 == pytest.approx(extruded / 1000.0)
    assert estimate.material_g == pytest.approx(printer.density_g_cm3 * estimate.material_cm3)
    rate = printer.print_speed_mm_s * printer.layer_height_mm * printer.line_width_mm
    assert estimate.hours == pytest.approx(extruded / rate * printer.overhead / 3600.0)
    section = math.pi * (printer.filament_diameter_mm / 2) ** 2
    assert estimate.filament_m == pytest.approx(extruded / section / 1000.0)
    assert json.loads(json.dumps(estimate.as_dict())) == estimate.as_dict()


def test_a_thin_piece_is_printed_solid() -> None:
    plate = _box((50.0, 50.0, 0.8))  # thinner than two walls of 0.4 mm each side
    estimate = print_estimate(plate, PrinterSettings(infill=0.0))
    assert estimate.material_cm3 == pytest.approx(plate.volume / 1000.0)


def test_printer_settings_are_checked() -> None:
    for bad in (
        {"layer_height_mm": 0.0},
        {"print_speed_mm_s": -60.0},
        {"infill": 1.5},
        {"perimeters": 0},
        {"overhead": 0.5},
        {"build_volume_mm": (250.0, 210.0, -1.0)},
    ):
        with pytest.raises(ValueError):
            PrinterSettings(**bad)
    with pytest.raises(ValueError, match="positive volume"):
        box = _box((10.0, 10.0, 10.0))
        print_estimate(Solid(box.vertices, box.faces[:, ::-1], "inside out"))


def test_cast_material_is_volume_times_density() -> None:
    assert cast_material(1000.0, SILICONE_DENSITY_G_CM3) == pytest.approx(1.1)
    assert cast_material(250_000.0, PLASTER_DENSITY_G_CM3) == pytest.approx(275.0)
    assert cast_material(0.0, 1.0) == 0.0
    with pytest.raises(ValueError):
        cast_material(-1.0, 1.0)
    with pytest.raises(ValueError):
        cast_material(1.0, 0.0)
