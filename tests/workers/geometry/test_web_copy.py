"""The web copy (web.glb): a GLB that reads back with the same mesh, upright (the scan's up is
glTF's +Y, by a rotation, not a mirror), centred, with its colours and a [0, 1] saliency."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh

from synthetic import MouldingSpec, generate_moulding
from tests.support.real_data import DEMOSTHENES, LAURANA, LION
from workers.geometry.analysis import analyse_mesh
from workers.geometry.mesh_io import load_mesh
from workers.geometry.saliency import DEFAULT_READING, mesh_saliency
from workers.geometry.simplify import simplify
from workers.geometry.up_axis import estimate_up_axis
from workers.geometry.web_copy import (
    PLASTER_RGB,
    SALIENCY_ATTRIBUTE,
    glb_json,
    linear_bytes,
    rotation_to_y_up,
    web_copy_glb,
)

MB = 1_000_000
AXES = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
    "oblique": (1.0, -2.0, 0.5),
}


def _read(glb: bytes) -> trimesh.Trimesh:
    mesh = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh", process=False)
    assert isinstance(mesh, trimesh.Trimesh)
    return mesh


def _saliency(mesh: trimesh.Trimesh) -> np.ndarray:
    return np.asarray(mesh.vertex_attributes[SALIENCY_ATTRIBUTE]).reshape(-1)


def _colours(glb: bytes) -> np.ndarray:
    # read as a scene: force="mesh" concatenates the geometry and loses COLOR_0 when the
    # primitive has a material (trimesh keeps it as the material visual's "color")
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", force="scene", process=False)
    (mesh,) = scene.geometry.values()
    return np.asarray(mesh.visual.vertex_attributes["color"])


def _extras(glb: bytes) -> dict[str, Any]:
    extras: dict[str, Any] = glb_json(glb)["scenes"][0]["extras"]
    return extras


def _face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = vertices[faces]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    return cross / np.maximum(np.linalg.norm(cross, axis=1, keepdims=True), 1e-300)


def _check_copy(
    glb: bytes,
    vertices: np.ndarray,
    faces: np.ndarray,
    up: tuple[float, float, float] | np.ndarray,
    colours: np.ndarray | None,
) -> trimesh.Trimesh:
    """Everything a web copy of (vertices, faces) must be, checked on the file itself."""
    document = glb_json(glb)
    primitive = document["meshes"][0]["primitives"][0]
    assert set(primitive["attributes"]) == {"POSITION", "NORMAL", "COLOR_0", SALIENCY_ATTRIBUTE}
    accessor = document["accessors"][primitive["attributes"][SALIENCY_ATTRIBUTE]]
    assert (accessor["componentType"], accessor["type"]) == (5126, "SCALAR")  # float32
    assert accessor["count"] == len(vertices)
    material = document["materials"][primitive["material"]]
    assert material["pbrMetallicRoughness"]["metallicFactor"] == 0.0  # not glTF's metal
    assert material["doubleSided"] is True

    loaded = _read(glb)
    assert len(loaded.vertices) == len(vertices)
    assert np.array_equal(loaded.faces, faces)
    # upright: the coordinate along the scan's up is glTF's Y, the box centred at the origin
    u = np.asarray(up, dtype=np.float64) / np.linalg.norm(up)
    size = float(np.ptp(vertices, axis=0).max())
    height = vertices @ u
    expected_y = height - (height.min() + height.max()) / 2
    assert np.abs(loaded.vertices[:, 1] - expected_y).max() < 1e-5 * size
    bounds = loaded.bounds
    assert np.abs(bounds[0] + bounds[1]).max() < 1e-5 * size
    # the whole placement, as the extras describe it, and a rotation: the winding still
    # faces the same way round the surface (a mirror would turn every normal inside out)
    extras = _extras(glb)
    rotation = np.asarray(extras["rotation"])
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    placed = vertices @ rotation.T + np.asarray(extras["translation"])
    assert np.abs(loaded.vertices - placed).max() < 1e-5 * size
    assert np.asarray(extras["centre"]) @ rotation.T + extras["translation"] == pytest.approx(
        np.zeros(3), abs=1e-6 * size
    )
    before = _face_normals(vertices, faces) @ rotation.T
    after = _face_normals(np.asarray(loaded.vertices, dtype=np.float64), faces)
    agreement = np.einsum("ij,ij->i", before, after)
    assert np.median(agreement) > 0.99 and (agreement > -0.5).mean() > 0.999
    # the normals the file carries are unit vectors on the side the winding says
    normals = np.asarray(loaded.vertex_normals)
    assert np.abs(np.linalg.norm(normals, axis=1) - 1).max() < 1e-4

    saliency = _saliency(loaded)
    assert saliency.dtype == np.float32
    assert saliency.min() == 0.0 and saliency.max() == 1.0

    rgba = _colours(glb)
    given = (
        np.tile(np.asarray(PLASTER_RGB, dtype=np.uint8), (len(vertices), 1))
        if colours is None
        else colours[:, :3]
    )
    assert np.array_equal(rgba[:, :3], linear_bytes(given))
    assert (rgba[:, 3] == 255).all()
    # the bytes: 12 a triangle (uint32 indices), 12 + 12 + 4 + 4 a vertex (position, normal,
    # colour, saliency), and the headers and JSON chunk
    assert len(glb) <= 12 * len(faces) + 32 * len(vertices) + 4096
    return loaded


@pytest.fixture(scope="module")
def moulding() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    generated = generate_moulding(
        MouldingSpec(pattern="egg-and-dart", repeats=3, target_vertices=6_000, seed=3, colour=True)
    )
    assert generated.vertex_colors is not None
    v, f = generated.vertices, generated.faces
    return v, f, mesh_saliency(v, f, reading=DEFAULT_READING), generated.vertex_colors


def test_a_synthetic_moulding_reads_back_z_up_as_y_up(
    moulding: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    v, f, s, colours = moulding
    glb = web_copy_glb(v, f, s, colours, up=(0, 0, 1), units="mm")
    assert glb[:4] == b"glTF"
    loaded = _check_copy(glb, v, f, (0, 0, 1), colours)
    # the usual Z-up to Y-up turn: (x, y, z) -> (x, z, -y), about the centre
    assert rotation_to_y_up((0, 0, 1)).tolist() == [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    assert np.ptp(loaded.vertices, axis=0) == pytest.approx(np.ptp(v, axis=0)[[0, 2, 1]], rel=1e-6)
    extras = _extras(glb)
    assert extras["units"] == "mm" and extras["metres_per_unit"] == 0.001
    assert extras["scaled"] is False
    assert extras["saliency"]["min"] == pytest.approx(s.min())
    assert extras["saliency"]["max"] == pytest.approx(s.max())
    # the saliency is this mesh's, normalised by its own range
    expected = (s - s.min()) / (s.max() - s.min())
    assert np.abs(_saliency(loaded) - expected).max() < 1e-6


@pytest.mark.parametrize("path", [LAURANA, LION, DEMOSTHENES], ids=lambda p: Path(p).stem)
def test_each_real_scan_reads_back(path: Path) -> None:
    mesh = load_mesh(path, path.suffix.lstrip("."))
    v, f = mesh.vertices, mesh.faces
    s = mesh_saliency(v, f, reading=DEFAULT_READING)
    up = estimate_up_axis(v, f)
    glb = web_copy_glb(v, f, s, mesh.vertex_colors, up=up.vector, units=mesh.units)
    _check_copy(glb, v, f, up.vector, mesh.vertex_colors)
    assert len(glb) < 2.5 * MB  # all three are under 64 k faces


def test_a_y_up_mesh_is_only_centred() -> None:
    mesh = load_mesh(LAURANA, "ply")  # the 3DHOP bust: Y-up, with colours
    v, f = mesh.vertices, mesh.faces
    glb = web_copy_glb(v, f, np.linalg.norm(v, axis=1), mesh.vertex_colors, up=(0, 1, 0))
    loaded = _check_copy(glb, v, f, (0, 1, 0), mesh.vertex_colors)
    extras = _extras(glb)
    assert extras["rotation"] == np.eye(3).tolist()
    centre = (v.min(axis=0) + v.max(axis=0)) / 2
    assert np.abs(loaded.vertices - (v - centre)).max() < 1e-4
    assert extras["centre"] == pytest.approx(centre.tolist())
    assert extras["units"] is None and extras["metres_per_unit"] is None


@pytest.mark.parametrize("axis", list(AXES))
def test_a_mesh_tall_along_its_up_is_tallest_along_y(
    axis: str, moulding: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
) -> None:
    v, f, s, _ = moulding
    u = np.asarray(AXES[axis]) / np.linalg.norm(AXES[axis])
    # stretch the moulding along u until that is by far its longest extent
    centred = v - v.mean(axis=0)
    tall = v + 8.0 * np.outer(centred @ u, u)
    height = float(np.ptp(tall @ u))
    glb = web_copy_glb(tall, f, s, up=AXES[axis])
    loaded = _check_copy(glb, tall, f, AXES[axis], None)
    extent = np.ptp(loaded.vertices, axis=0)
    assert int(np.argmax(extent)) == 1, extent
    assert extent[1] == pytest.approx(height, rel=1e-6)
    assert np.linalg.det(rotation_to_y_up(AXES[axis])) == pytest.approx(1.0)
    assert rotation_to_y_up(AXES[axis]) @ u == pytest.approx([0.0, 1.0, 0.0])


def test_the_default_simplification_fits_in_5_mb() -> None:
    generated = generate_moulding(
        MouldingSpec(pattern="egg-and-dart", target_vertices=60_000, seed=5, colour=True)
    )
    assert generated.vertex_colors is not None
    v, f = simplify(generated.vertices, generated.faces, target_faces=100_000)
    assert len(f) == pytest.approx(100_000, rel=0.01)
    s = mesh_saliency(v, f, reading=DEFAULT_READING)
    colours = generated.vertex_colors[: len(v)]  # any colours: the size does not depend on them
    glb = web_copy_glb(v, f, s, colours, up=(0, 0, 1), units="mm")
    flat = web_copy_glb(v, f, s, colours, up=(0, 0, 1), units="mm", include_normals=False)
    assert len(glb) <= 5 * MB, len(glb)
    # the normals' 12 bytes a vertex, and their accessor and buffer view in the JSON
    assert 12 * len(v) <= len(glb) - len(flat) <= 12 * len(v) + 512
    assert "NORMAL" not in glb_json(flat)["meshes"][0]["primitives"][0]["attributes"]
    assert len(_read(flat).vertices) == len(v)


def test_the_same_input_gives_the_same_bytes(
    moulding: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    v, f, s, colours = moulding
    first = web_copy_glb(v, f, s, colours, up=(0, 0, 1), units="mm")
    assert web_copy_glb(v.copy(), f.copy(), s.copy(), colours.copy(), up=(0, 0, 1), units="mm") == (
        first
    )
    assert web_copy_glb(v, f, s, colours, up=(0, 0, -1), units="mm") != first


def test_a_constant_saliency_is_all_zero_and_bad_input_is_refused(
    moulding: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    v, f, s, colours = moulding
    flat = _read(web_copy_glb(v, f, np.full(len(v), 0.25)))
    assert (_saliency(flat) == 0.0).all()
    with pytest.raises(ValueError, match="saliency"):
        web_copy_glb(v, f, s[:-1])
    with pytest.raises(ValueError, match="saliency"):
        web_copy_glb(v, f, np.where(np.arange(len(v)) == 3, np.nan, s))
    with pytest.raises(ValueError, match="vertex_colors"):
        web_copy_glb(v, f, s, colours[:-1])
    with pytest.raises(ValueError, match="up"):
        web_copy_glb(v, f, s, up=(0, 0, 0))
    with pytest.raises(ValueError, match="units"):
        web_copy_glb(v, f, s, units="parsec")
    with pytest.raises(ValueError):
        web_copy_glb(v, np.zeros((0, 3), dtype=np.int64), s)


def test_colours_are_written_linear_and_come_back_close_in_srgb() -> None:
    levels = np.arange(256, dtype=np.uint8)
    linear = linear_bytes(levels)
    assert linear[0] == 0 and linear[255] == 255 and (np.diff(linear.astype(int)) >= 0).all()
    # back to sRGB for the screen, as a viewer does: the same colour within a few levels
    back = 255 * np.where(
        linear / 255 <= 0.0031308, 12.92 * linear / 255, 1.055 * (linear / 255) ** (1 / 2.4) - 0.055
    )
    assert np.abs(back - levels)[levels >= 40].max() <= 2
    assert np.abs(back - levels).max() <= 6  # the darkest levels share few linear bytes


def test_the_analysis_stores_a_web_copy_of_its_simplification(
    moulding: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
) -> None:
    v, f, _, colours = moulding
    out = analyse_mesh(v, f, target_faces=6_000, viewpoints=24, vertex_colors=colours, units="mm")
    glb, media_type = out.files["web.glb"]
    assert media_type == "model/gltf-binary"
    summary = out.summary
    assert summary["web_copy"]["bytes"] == len(glb)
    assert summary["web_copy"]["coloured"] is True
    assert "web_copy_s" in summary["timings"]
    loaded = _read(glb)
    simplified, web = summary["simplified"], summary["web_copy"]
    assert len(loaded.vertices) == simplified["vertices"] == web["vertices"]
    assert len(loaded.faces) == simplified["faces"] == web["faces"]
    saliency = _saliency(loaded)
    assert saliency.min() == 0.0 and saliency.max() == 1.0
    # the colours are the scan's (each simplified vertex takes its nearest vertex's)
    palette = {tuple(c) for c in linear_bytes(colours[:, :3]).tolist()}
    assert {tuple(c) for c in _colours(glb)[:, :3].tolist()} <= palette
    extras = _extras(glb)
    assert extras["up"] == list(AXES[summary["up_axis"]["axis"]])
    assert extras["units"] == "mm"
