"""Tests for workers.geometry.fabrication.export: binary STL, 3MF and the preview PNG."""

from __future__ import annotations

import io
import struct
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest
import trimesh

from workers.geometry.fabrication.export import preview_png, stl_bytes, threemf_bytes
from workers.geometry.fabrication.solid import Solid, from_manifold, to_manifold

_CORE = "{http://schemas.microsoft.com/3dmanufacturing/core/2015/02}"


def _piece() -> Solid:
    """A plate with a bump on its face: a small piece in the print frame (back on Z = 0)."""
    plate = trimesh.creation.box(extents=(60.0, 30.0, 6.0))
    plate.apply_translation((0.0, 0.0, 3.0))
    bump = trimesh.creation.icosphere(subdivisions=3, radius=8.0)
    bump.apply_translation((0.0, 0.0, 6.0))
    parts = [Solid(np.asarray(m.vertices), np.asarray(m.faces), "part") for m in (plate, bump)]
    return from_manifold(to_manifold(parts[0]) + to_manifold(parts[1]), "piece-03")


def test_stl_reads_back_with_the_same_volume() -> None:
    piece = _piece()
    data = stl_bytes(piece)
    assert len(data) == 84 + 50 * len(piece.faces)
    assert not data.startswith(b"solid")  # would read as ASCII STL
    assert b"piece-03" in data[:80] and b"mm" in data[:80]
    assert struct.unpack("<I", data[80:84])[0] == len(piece.faces)
    mesh = trimesh.load(io.BytesIO(data), file_type="stl")
    assert isinstance(mesh, trimesh.Trimesh)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(piece.volume, rel=1e-6)
    records = np.frombuffer(
        data[84:], dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", 9), ("a", "<u2")])
    )
    assert np.allclose(np.linalg.norm(records["n"], axis=1), 1.0, atol=1e-6)
    # the normals point out: along the face's winding
    corners = records["v"].reshape(-1, 3, 3).astype(np.float64)
    winding = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert (np.einsum("ij,ij->i", winding, records["n"]) > 0).all()


def test_3mf_is_a_package_of_one_object_per_solid() -> None:
    piece, other = _piece(), Solid(_piece().vertices + 100.0, _piece().faces, 'other "B" & co')
    data = threemf_bytes([piece, other])
    with zipfile.ZipFile(io.BytesIO(data)) as package:
        assert package.namelist() == ["[Content_Types].xml", "_rels/.rels", "3D/3dmodel.model"]
        types = ElementTree.fromstring(package.read("[Content_Types].xml"))
        relationships = ElementTree.fromstring(package.read("_rels/.rels"))
        model = ElementTree.fromstring(package.read("3D/3dmodel.model"))
    extensions = {default.get("Extension"): default.get("ContentType") for default in types}
    assert extensions["model"] == "application/vnd.ms-package.3dmanufacturing-3dmodel+xml"
    (relationship,) = list(relationships)
    assert relationship.get("Target") == "/3D/3dmodel.model"
    assert (
        relationship.get("Type") == "http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"
    )

    assert model.tag == f"{_CORE}model" and model.get("unit") == "millimeter"
    objects = model.findall(f"{_CORE}resources/{_CORE}object")
    assert [obj.get("name") for obj in objects] == ["piece-03", 'other "B" & co']
    assert all(obj.get("type") == "model" for obj in objects)
    items = model.findall(f"{_CORE}build/{_CORE}item")
    assert [item.get("objectid") for item in items] == [obj.get("id") for obj in objects]
    for obj, solid in zip(objects, (piece, other), strict=True):
        vertices = np.array(
            [
                [float(vertex.get(axis)) for axis in "xyz"]  # type: ignore[arg-type]
                for vertex in obj.iter(f"{_CORE}vertex")
            ]
        )
        triangles = np.array(
            [
                [int(triangle.get(key)) for key in ("v1", "v2", "v3")]  # type: ignore[arg-type]
                for triangle in obj.iter(f"{_CORE}triangle")
            ]
        )
        assert vertices.shape == solid.vertices.shape and triangles.shape == solid.faces.shape
        assert np.array_equal(vertices, solid.vertices)  # float64 round trip: exactly
        assert np.array_equal(triangles, solid.faces)


def test_3mf_bytes_are_deterministic() -> None:
    piece = _piece()
    assert threemf_bytes([piece]) == threemf_bytes([piece])
    with zipfile.ZipFile(io.BytesIO(threemf_bytes([piece]))) as package:
        assert {entry.date_time for entry in package.infolist()} == {(1980, 1, 1, 0, 0, 0)}


def test_3mf_needs_a_solid() -> None:
    with pytest.raises(ValueError, match="at least one"):
        threemf_bytes([])
    with pytest.raises(ValueError, match="does not exist"):
        threemf_bytes([Solid(np.zeros((3, 3)), np.array([[0, 1, 3]]), "broken")])


def test_the_preview_is_a_png_of_the_piece() -> None:
    pytest.importorskip("moderngl")
    from PIL import Image

    from workers.geometry.render import default_renderer

    try:
        default_renderer().ctx  # noqa: B018 - creating the context is the check
    except RuntimeError as exc:
        pytest.skip(f"no headless OpenGL: {exc}")
    png = preview_png(_piece(), size=160)
    assert png.startswith(b"\x89PNG")
    image = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    assert image.shape == (160, 160, 3)
    background = (image == 255).all(axis=2)
    assert background[0, 0] and background[0, -1]  # white corners
    assert 0.1 < (~background).mean() < 0.9  # the piece, framed, fills much of the picture
    assert image[~background].std() > 5  # shaded, not flat
    with pytest.raises(ValueError, match="16 pixels"):
        preview_png(_piece(), size=8)
