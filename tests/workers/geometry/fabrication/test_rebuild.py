"""Default orders that used to fail (issue 18): a closed model's slab capped at its planes, a
scan whose own triangles cross resampled as a height field; the clean path stays the scan's
own triangles."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from demo.records import demo_catalogue
from synthetic import generate_moulding
from synthetic.cad_ornament import cad_ornament
from workers.geometry.fabrication import rebuild
from workers.geometry.fabrication.orders import Order, SourceSurface, fabricate
from workers.geometry.fabrication.rebuild import capped_slab, heightfield_solid
from workers.geometry.fabrication.relief import relief_solid
from workers.geometry.fabrication.validation import validate
from workers.geometry.segmentation import SegmentationParams, segment_motif

PERIOD = 30.0


def _relief(nx: int = 61, ny: int = 21) -> tuple[np.ndarray, np.ndarray]:
    """An open relief: z = 2 + sin along two periods, 20 mm across."""
    xs, ys = np.linspace(0.0, 2 * PERIOD, nx), np.linspace(0.0, 20.0, ny)
    gx, gy = np.meshgrid(xs, ys)
    z = 2.0 + np.sin(2 * np.pi * gx / PERIOD) * np.sin(np.pi * gy / 20.0)
    vertices = np.column_stack([gx.ravel(), gy.ravel(), z.ravel()])
    index = np.arange(nx * ny).reshape(ny, nx)
    a, b = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
    c, d = index[1:, 1:].ravel(), index[1:, :-1].ravel()
    return vertices, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])


def _source_of(
    vertices: np.ndarray, faces: np.ndarray, params: SegmentationParams | None = None
) -> SourceSurface:
    found = segment_motif(vertices, faces, params=params)
    assert found.found, found.message
    motif = found.motif_vertices.astype(np.float32).astype(np.float64)  # as its PLY stores it
    between = tuple(float(p @ found.axis) for p, _ in found.planes)
    return SourceSurface(motif, found.motif_faces, axis=found.axis, between=between)  # type: ignore[arg-type]


def test_height_field_of_a_clean_relief_matches_the_scans_own() -> None:
    v, f = _relief()
    axis, between = np.array([1.0, 0.0, 0.0]), (0.0, PERIOD)
    own = relief_solid(v, f, axis=axis, between=between, thickness_mm=3.0)
    field = heightfield_solid(v, f, axis=axis, between=between, thickness_mm=3.0, cell_mm=0.25)
    assert validate(field).printable
    assert field.volume == pytest.approx(own.volume, rel=0.01)
    # planar ends one period apart (to the kernel's tidying, 1e-5 mm): copies meet face to face
    assert field.vertices[:, 0].min() == pytest.approx(0.0, abs=1e-5)
    assert field.vertices[:, 0].max() == pytest.approx(PERIOD, abs=1e-5)
    assert field.info["period_mm"] == PERIOD and "height field" in field.info["front"]


def test_height_field_cells_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(rebuild, "MAX_HEIGHTFIELD_CELLS", 5_000)
    v, f = _relief()
    field = heightfield_solid(v, f, axis=np.array([1.0, 0, 0]), between=(0.0, PERIOD), cell_mm=0.01)
    assert len(field.faces) <= 2 * 5_000 + 4 * 300  # top cells, walls and the back's fan
    assert validate(field).printable


def test_a_closed_models_slab_is_capped_exactly() -> None:
    piece = cad_ornament("dentil", 5, 40.0)
    whole = trimesh.Trimesh(piece.vertices, piece.faces, process=False).volume
    source = _source_of(piece.vertices, piece.faces)
    slab = capped_slab(
        source.vertices, source.faces, axis=source.axis, between=source.between,  # type: ignore[arg-type]
    )  # fmt: skip
    assert slab is not None and validate(slab).printable
    assert slab.volume == pytest.approx(whole / 5, rel=1e-4)  # one period of five
    assert "capped" in slab.info["front"]
    # an open relief is not such a slab
    v, f = _relief()
    assert capped_slab(v, f, axis=np.array([1.0, 0, 0]), between=(0.0, PERIOD)) is None


def test_default_orders_of_a_cad_model_print() -> None:
    source = _source_of(*(lambda p: (p.vertices, p.faces))(cad_ornament("arcade", 5, 40.0)))
    for product in ("motif", "pieces", "mould"):
        result = fabricate(source, Order(product=product))
        assert all(part.validation.printable or part.role == "cast" for part in result.parts)
        assert result.summary["front"] == "a closed solid's slab, capped at the cutting planes"


@pytest.mark.parametrize(
    ("filename", "before"),
    [("jack-0008.ply", "pairs of faces intersect"), ("jack-0021.ply", "folds back")],
)
def test_demo_scans_that_did_not_print_now_do(filename: str, before: str) -> None:
    """Two demo mouldings whose default orders failed (the reason each gave then), cut where
    the segmentation cut them before it moved cuts to plain sections."""
    item = next(i for i in demo_catalogue() if i.filename == filename)
    scan = generate_moulding(item.spec)
    source = _source_of(scan.vertices, scan.faces, SegmentationParams(cut_where_plain=False))
    result = fabricate(source, Order(product="motif"))
    assert "height field" in result.summary["front"]
    assert before in result.summary["rebuilt_because"]
    for part in result.parts:
        assert validate(part.solid).printable
        mesh = trimesh.Trimesh(part.solid.vertices, part.solid.faces, process=False)
        assert mesh.is_watertight and mesh.volume > 0


def test_a_clean_motif_keeps_the_scans_own_triangles() -> None:
    v, f = _relief()
    source = SourceSurface(v, f, axis=np.array([1.0, 0, 0]), between=(0.0, PERIOD))
    result = fabricate(source, Order(product="motif"))
    assert result.summary["front"] == "the scan's own triangles"
    assert "rebuilt_because" not in result.summary


def test_a_two_part_mould_splits_through_the_crest_with_keys() -> None:
    from workers.geometry.fabrication.mould import casting_mould, two_part_mould

    v, f = _relief()
    master = relief_solid(v, f, axis=np.array([1.0, 0, 0]), between=(0.0, PERIOD))
    one = casting_mould(master, wall_mm=8.0)
    lower, upper = two_part_mould(master, wall_mm=8.0)
    for half in (lower, upper):
        assert validate(half).watertight and half.volume > 0
    # the keys add to one half what they take from the other: the silicone is the same
    assert lower.volume + upper.volume == pytest.approx(one.volume, rel=1e-6)
    assert lower.info["keys"] == 4 and lower.info["cavity_mm3"] == pytest.approx(
        one.info["cavity_mm3"]
    )
    # the parting plane runs through the crest: the relief stands highest at mid-face here
    parting = lower.info["parting_y_mm"]
    assert parting == pytest.approx(10.0, abs=1.0)  # sin(pi y / 20) peaks at y = 10
    assert lower.vertices[:, 1].max() <= parting + 8.0 * 0.3 + 0.5 + 1e-6  # only keys pass
    assert upper.vertices[:, 1].min() >= parting - 1e-6


def test_a_two_part_mould_order_and_pin_fit() -> None:
    v, f = _relief()
    source = SourceSurface(v, f, axis=np.array([1.0, 0, 0]), between=(0.0, PERIOD))
    result = fabricate(source, Order(product="mould", mould_parts=2))
    cast = [p.solid.name for p in result.parts if p.role == "cast"]
    assert cast == ["mould-lower", "mould-upper"]
    assert result.summary["mould"]["parts"] == 2 and "parting_y_mm" in result.summary["mould"]
    with pytest.raises(ValueError, match="mould_parts"):
        Order(product="mould", mould_parts=3)
    with pytest.raises(ValueError, match="chamfer"):
        Order(product="pieces", pin_chamfer_mm=3.0)  # more than the 2.5 mm radius
    assert Order(product="pieces", pin_clearance_mm=0.35).pin_spec().hole_radius_mm == 2.85
