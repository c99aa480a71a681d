"""Tests for workers.geometry.mesh_io: format detection, sniffing and faithful loading."""

from __future__ import annotations

import importlib.util
import json
import struct
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from tests.support import meshes
from tests.support.real_data import REAL_DATA
from workers.geometry.mesh_io import (
    SNIFF_HEAD_BYTES,
    SUPPORTED_FORMATS,
    LoadedMesh,
    MeshFormatError,
    UnsupportedFormatError,
    format_from_filename,
    load_mesh,
    sniff,
)

REAL_SCANS = REAL_DATA  # copied into the repository with their attribution
requires_real_scans = pytest.mark.skipif(
    not REAL_SCANS.is_dir(), reason=f"real scan directory {REAL_SCANS} is not available"
)


def float32_exact(vertices: np.ndarray) -> np.ndarray:
    """Round coordinates to float32 so formats storing float32 must reproduce them exactly."""
    return np.asarray(vertices, dtype=np.float32).astype(np.float64)


def scan_like_box() -> tuple[np.ndarray, np.ndarray]:
    """A subdivided box with irregular, float32-representable coordinates."""
    vertices, faces = meshes.box_mesh(3, size=(120.0, 80.0, 45.0))
    jitter = np.random.default_rng(3).normal(scale=0.37, size=vertices.shape)
    return float32_exact(vertices + jitter), faces


def assert_valid_loaded(mesh: LoadedMesh) -> None:
    assert mesh.vertices.dtype == np.float64 and mesh.vertices.ndim == 2
    assert mesh.vertices.shape[1] == 3
    assert mesh.faces.dtype == np.int64 and mesh.faces.shape[1] == 3
    assert mesh.faces.min() >= 0 and mesh.faces.max() < len(mesh.vertices)
    if mesh.vertex_colors is not None:
        assert mesh.vertex_colors.dtype == np.uint8
        assert mesh.vertex_colors.shape == (len(mesh.vertices), 4)
    assert isinstance(mesh.notes, tuple) and all(isinstance(n, str) for n in mesh.notes)


# --------------------------------------------------------------------------- file names


@pytest.mark.parametrize(
    ("filename", "expected"),
    [
        ("bust.ply", "ply"),
        ("Capital_03.PLY", "ply"),
        ("/uploads/lion.Obj", "obj"),
        ("frieze.part2.stl", "stl"),
        ("shape.off", "off"),
        ("scene.GLB", "glb"),
        ("scene.gltf", "gltf"),
    ],
)
def test_format_from_filename_accepts_supported_extensions(filename, expected):
    assert format_from_filename(filename) == expected


@pytest.mark.parametrize("filename", ["photo.png", "scan.ply.7z", "archive.tar.gz", "x.fbx"])
def test_format_from_filename_rejects_other_extensions_listing_accepted(filename):
    with pytest.raises(UnsupportedFormatError) as error:
        format_from_filename(filename)
    for fmt in SUPPORTED_FORMATS:
        assert f".{fmt}" in str(error.value)


@pytest.mark.parametrize("filename", ["README", ".ply", ""])
def test_format_from_filename_rejects_missing_extension(filename):
    with pytest.raises(UnsupportedFormatError, match="no extension"):
        format_from_filename(filename)


def test_unsupported_format_error_is_a_mesh_format_error():
    assert issubclass(UnsupportedFormatError, MeshFormatError)
    assert issubclass(MeshFormatError, ValueError)


def test_sniff_and_load_reject_unknown_format_argument(tmp_path):
    path = meshes.write_ply(tmp_path / "box.ply", *meshes.box_mesh(1))
    with pytest.raises(UnsupportedFormatError):
        sniff(path, "fbx")
    with pytest.raises(UnsupportedFormatError):
        load_mesh(path, "fbx")


# --------------------------------------------------------------------------- malformed files


@pytest.fixture(scope="module")
def malformed(tmp_path_factory) -> dict[str, meshes.MalformedCase]:
    return meshes.malformed_cases(tmp_path_factory.mktemp("malformed"))


def _case_names() -> list[str]:
    with tempfile.TemporaryDirectory() as directory:
        return sorted(meshes.malformed_cases(directory))


@pytest.mark.parametrize("name", _case_names())
def test_malformed_file_is_rejected_at_the_right_stage(malformed, name):
    case = malformed[name]
    if case.stage == "sniff":
        with pytest.raises(MeshFormatError) as error:
            sniff(case.path, case.fmt)
        assert case.message_fragment.lower() in str(error.value).lower()
    else:
        sniff(case.path, case.fmt)  # header-level checks pass; the defect is in the data
    with pytest.raises(MeshFormatError) as error:
        load_mesh(case.path, case.fmt)
    assert case.message_fragment.lower() in str(error.value).lower()


def test_png_renamed_ply_message_names_both_formats(tmp_path):
    path = meshes.write_png_renamed_ply(tmp_path / "photo.ply")
    with pytest.raises(MeshFormatError, match="(?i)this looks like a PNG image, not a PLY file"):
        sniff(path, "ply")


def test_ply_absurd_vertex_count_reports_count_and_file_size(tmp_path):
    path = meshes.write_ply_header_with_vertex_count(tmp_path / "huge.ply", 10**12)
    with pytest.raises(MeshFormatError) as error:
        sniff(path, "ply")
    message = str(error.value)
    assert "1,000,000,000,000 vertices" in message
    assert f"{path.stat().st_size:,} bytes" in message


def test_ascii_ply_absurd_vertex_count(tmp_path):
    path = meshes.write_ply_header_with_vertex_count(tmp_path / "huge.ply", 10**12, binary=False)
    with pytest.raises(MeshFormatError, match="corrupt"):
        sniff(path, "ply")


def test_ply_header_count_slightly_too_large_is_truncation(tmp_path):
    path = meshes.write_ply_header_with_vertex_count(tmp_path / "cut.ply", 5)
    with pytest.raises(MeshFormatError, match="truncated"):
        sniff(path, "ply")


def test_truncated_binary_ply_message_gives_missing_bytes(tmp_path):
    path = meshes.write_truncated_binary_ply(tmp_path / "cut.ply", keep_fraction=0.9)
    with pytest.raises(MeshFormatError, match=r"truncated.*missing"):
        sniff(path, "ply")


def test_truncated_quad_ply_passes_sniff_but_fails_load(tmp_path):
    # sniff assumes triangles (the smallest faces), so a cut quad mesh is found by load_mesh
    vertices, quads = meshes.quad_box()
    path = meshes.write_ply(tmp_path / "quads.ply", vertices, quads)
    path.write_bytes(path.read_bytes()[:-10])
    sniff(path, "ply")
    with pytest.raises(MeshFormatError, match="truncated"):
        load_mesh(path, "ply")


def test_truncated_ascii_ply_fails_load(tmp_path):
    vertices, faces = meshes.box_mesh(2)
    path = meshes.write_ply(tmp_path / "cut.ply", vertices, faces, binary=False)
    text = path.read_bytes()
    path.write_bytes(text[: len(text) - 40])
    with pytest.raises(MeshFormatError, match="truncated"):
        load_mesh(path, "ply")


@pytest.mark.parametrize(
    ("header_lines", "fragment"),
    [
        (["ply", "element vertex 1", "property float x", "end_header"], "no 'format' line"),
        (["ply", "format ascii 2.0", "end_header"], "version 1.0"),
        (["ply", "format ascii 1.0", "property float x", "end_header"], "before any element"),
        (["ply", "format ascii 1.0", "element vertex lots", "end_header"], "whole number"),
        (["ply", "format ascii 1.0", "element vertex 1", "banana", "end_header"], "banana"),
        (
            ["ply", "format ascii 1.0", "element vertex 1", "property float x", "end_header"],
            "no 'y' coordinate",
        ),
        (
            [
                "ply",
                "format ascii 1.0",
                "element vertex 1",
                "property float x",
                "property float y",
                "property float z",
                "element face 1",
                "property list uchar int corners",
                "end_header",
            ],
            "vertex_indices",
        ),
        (
            [
                "ply",
                "format ascii 1.0",
                "element vertex 1",
                "property float x",
                "property float y",
                "property float z",
                "element face 1",
                "property list float int vertex_indices",
                "end_header",
            ],
            "count type must be an integer",
        ),
        (
            [
                "ply",
                "format ascii 1.0",
                "element vertex 0",
                "property float x",
                "property float y",
                "property float z",
                "end_header",
            ],
            "0 vertices",
        ),
    ],
)
def test_malformed_ply_headers(tmp_path, header_lines, fragment):
    path = meshes.write_ply_with_header(tmp_path / "bad.ply", header_lines, b"0 0 0\n" * 4)
    with pytest.raises(MeshFormatError) as error:
        sniff(path, "ply")
    assert fragment in str(error.value)


def test_ply_not_starting_with_ply(tmp_path):
    path = tmp_path / "notes.ply"
    path.write_text("hello world\n")
    with pytest.raises(MeshFormatError, match="starts with the line 'ply'"):
        sniff(path, "ply")


def test_ply_header_longer_than_sniff_window(tmp_path):
    comments = ["x" * 100] * (SNIFF_HEAD_BYTES // 100 + 10)
    path = meshes.write_ply(tmp_path / "chatty.ply", *meshes.box_mesh(1), comments=comments)
    with pytest.raises(MeshFormatError, match="end_header"):
        sniff(path, "ply")


def test_ply_with_garbled_ascii_number(tmp_path):
    path = meshes.write_ply(tmp_path / "box.ply", *meshes.box_mesh(1), binary=False)
    path.write_bytes(path.read_bytes().replace(b"\n1 0 0\n", b"\n1 zero 0\n", 1))
    with pytest.raises(MeshFormatError, match="'zero' is not a valid number"):
        load_mesh(path, "ply")


def test_ply_with_fractional_ascii_index(tmp_path):
    path = meshes.write_ply(tmp_path / "box.ply", *meshes.box_mesh(1), binary=False)
    data = path.read_bytes()
    last_line = data.rstrip().rsplit(b"\n", 1)[1]
    path.write_bytes(data.replace(last_line, last_line[:-1] + b"1.5"))
    with pytest.raises(MeshFormatError, match="fractional"):
        load_mesh(path, "ply")


def test_ply_with_face_of_two_corners(tmp_path):
    vertices, faces = meshes.box_mesh(2)
    polygons = [*faces.tolist()[:5], [0, 1], *faces.tolist()[5:]]
    path = meshes.write_ply(tmp_path / "edge.ply", vertices, polygons, binary=False)
    with pytest.raises(MeshFormatError, match="Face 5 .* only 2 corners"):
        load_mesh(path, "ply")


def test_binary_ply_smaller_than_its_triangles_is_rejected_by_sniff(tmp_path):
    # sniff's size bound counts every face as a triangle, which is exact for binary PLY
    vertices, faces = meshes.box_mesh(2)
    polygons = [*faces.tolist()[:5], [0, 1], *faces.tolist()[5:]]
    path = meshes.write_ply(tmp_path / "edge.ply", vertices, polygons)
    with pytest.raises(MeshFormatError, match="at least 3 corners"):
        sniff(path, "ply")


def test_nan_message_gives_count_and_first_index(tmp_path):
    path = meshes.write_ply_with_nan(tmp_path / "nan.ply", bad_vertices=(5, 9, 11))
    with pytest.raises(MeshFormatError) as error:
        load_mesh(path, "ply")
    assert "3 vertices have NaN or infinite coordinates" in str(error.value)
    assert "vertex 5" in str(error.value)


def test_face_index_past_end_message_gives_index_and_vertex_count(tmp_path):
    path = meshes.write_ply_with_face_index_past_end(tmp_path / "bad.ply", bad_index=1000)
    with pytest.raises(MeshFormatError) as error:
        load_mesh(path, "ply")
    assert "vertex index 1,000" in str(error.value)
    assert "only 26 vertices" in str(error.value)
    assert "Face 7" in str(error.value)


def test_obj_relative_index_before_first_vertex(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -4\n")
    with pytest.raises(MeshFormatError, match="before the first vertex"):
        load_mesh(path, "obj")


def test_obj_index_zero(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n")
    with pytest.raises(MeshFormatError, match="start at 1"):
        load_mesh(path, "obj")


def test_obj_vertex_with_two_coordinates(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(MeshFormatError, match="Line 2 .* 2 coordinate"):
        load_mesh(path, "obj")


def test_obj_face_with_two_corners(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2\n")
    with pytest.raises(MeshFormatError, match="Line 5 .* at least 3"):
        load_mesh(path, "obj")


@pytest.mark.parametrize(
    "text",
    ["hello there\nthis is a letter\n", "<html><body>not a mesh</body></html>\n"],
)
def test_text_that_is_not_obj(tmp_path, text):
    path = tmp_path / "letter.obj"
    path.write_text(text)
    with pytest.raises(MeshFormatError, match="not an OBJ keyword"):
        sniff(path, "obj")


def test_obj_with_only_comments(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("# exported by nothing\n\n")
    with pytest.raises(MeshFormatError, match="only comments"):
        sniff(path, "obj")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("PLY\n3 1 0\n", "should start with 'OFF'"),
        ("OFF\n3 x 0\n", "malformed"),
        ("OFF\n", "malformed"),
        ("OFF BINARY\n3 1 0\n", "Binary OFF"),
        ("4OFF\n3 1 0\n", "dimensional"),
        ("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n", "contains no faces"),
        ("OFF\n0 0 0\n", "0 vertices"),
        ("OFF\n1000000 2000000 0\n0 0 0\n", "truncated or its header is corrupt"),
    ],
)
def test_malformed_off_heads(tmp_path, text, fragment):
    path = tmp_path / "bad.off"
    path.write_text(text)
    with pytest.raises(MeshFormatError, match=fragment):
        sniff(path, "off")


def test_off_with_missing_face_lines(tmp_path):
    path = tmp_path / "cut.off"
    path.write_text("OFF\n4 3 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n")
    sniff(path, "off")
    with pytest.raises(MeshFormatError, match="truncated"):
        load_mesh(path, "off")


def test_off_face_announcing_more_corners_than_listed(tmp_path):
    path = tmp_path / "bad.off"
    path.write_text("OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n5 0 1 3\n")
    with pytest.raises(MeshFormatError, match="announces 5 corners"):
        load_mesh(path, "off")


def test_binary_stl_size_mismatch_message(tmp_path):
    path = meshes.write_stl_with_wrong_size(tmp_path / "box.stl", extra_bytes=7)
    with pytest.raises(MeshFormatError) as error:
        sniff(path, "stl")
    assert "12 triangles" in str(error.value)
    assert "684 bytes" in str(error.value)


def test_binary_stl_header_starting_with_solid_is_still_binary(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    path = meshes.write_stl(tmp_path / "box.stl", vertices, faces)
    data = bytearray(path.read_bytes())
    data[:5] = b"solid"
    path.write_bytes(bytes(data))
    mesh = load_mesh(path, "stl")
    assert mesh.faces.shape == (12, 3)
    path.write_bytes(bytes(data[:-3]))  # broken binary STL that starts with "solid"
    with pytest.raises(MeshFormatError, match="binary STL"):
        sniff(path, "stl")


def test_tiny_non_stl(tmp_path):
    path = tmp_path / "tiny.stl"
    path.write_bytes(b"\x00\x01\x02")
    with pytest.raises(MeshFormatError, match="too small"):
        sniff(path, "stl")


def test_ascii_stl_with_facet_of_two_vertices(tmp_path):
    path = meshes.write_stl(tmp_path / "box.stl", *meshes.box_mesh(1), binary=False)
    text = path.read_text()
    first_vertex = text.index("vertex")
    line_end = text.index("\n", first_vertex)
    path.write_text(text[:first_vertex] + text[line_end + 1 :])
    with pytest.raises(MeshFormatError, match="every facet needs exactly 3"):
        load_mesh(path, "stl")


def test_gltf_json_text_uploaded_as_glb(tmp_path):
    path = meshes.write_gltf(tmp_path / "scene.glb", [meshes.box_mesh(1)])
    with pytest.raises(MeshFormatError, match="upload it with the .gltf extension"):
        sniff(path, "glb")


def test_glb_uploaded_as_gltf(tmp_path):
    path = meshes.write_glb(tmp_path / "scene.gltf", [meshes.box_mesh(1)])
    with pytest.raises(MeshFormatError, match="looks like a GLB"):
        sniff(path, "gltf")


def test_gltf_invalid_json(tmp_path):
    path = tmp_path / "broken.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "meshes": [')
    sniff(path, "gltf")
    with pytest.raises(MeshFormatError, match="JSON is invalid"):
        load_mesh(path, "gltf")


def test_gltf_not_json(tmp_path):
    path = tmp_path / "notes.gltf"
    path.write_text("this is not json")
    with pytest.raises(MeshFormatError, match="JSON text"):
        sniff(path, "gltf")


def test_glb_with_broken_accessor_is_a_mesh_format_error(tmp_path):
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"},
            {"bufferView": 7, "componentType": 5125, "count": 3, "type": "SCALAR"},
        ],
    }
    path = meshes.write_glb_raw(tmp_path / "broken.glb", document, b"\x00" * 36)
    sniff(path, "glb")
    with pytest.raises(MeshFormatError, match="damaged or garbled"):
        load_mesh(path, "glb")


def test_glb_with_draco_compression_is_rejected_without_decoder(tmp_path):
    if importlib.util.find_spec("DracoPy") is not None:
        pytest.skip("DracoPy is installed, so Draco files can be decoded")
    path = meshes.write_glb(tmp_path / "box.glb", [meshes.box_mesh(1)])
    document = json.loads(
        path.read_bytes()[20 : 20 + struct.unpack_from("<I", path.read_bytes(), 12)[0]]
    )
    document["extensionsUsed"] = ["KHR_draco_mesh_compression"]
    document["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    meshes.write_glb_raw(path, document, b"\x00" * 4)
    with pytest.raises(MeshFormatError, match="KHR_draco_mesh_compression"):
        load_mesh(path, "glb")


# --------------------------------------------------------------------------- robustness

ROBUSTNESS_SOURCES = [
    ("ply", {"binary": True}),
    ("ply", {"binary": False}),
    ("ply", {"binary": True, "big_endian": True}),
    ("obj", {}),
    ("off", {}),
    ("stl", {"binary": True}),
    ("stl", {"binary": False}),
    ("glb", {}),
    ("gltf", {}),
]


def _write_any(path: Path, fmt: str, options: dict, vertices, faces) -> Path:
    if fmt == "ply":
        return meshes.write_ply(path, vertices, faces, **options)
    if fmt == "obj":
        return meshes.write_obj(path, vertices, faces, **options)
    if fmt == "off":
        return meshes.write_off(path, vertices, faces, **options)
    if fmt == "stl":
        return meshes.write_stl(path, vertices, faces, **options)
    if fmt == "glb":
        return meshes.write_glb(path, [(vertices, faces)])
    return meshes.write_gltf(path, [(vertices, faces)])


@pytest.mark.parametrize(("fmt", "options"), ROBUSTNESS_SOURCES)
def test_corrupted_files_only_raise_mesh_format_error(tmp_path, fmt, options):
    """Random byte damage and truncation must never leak IndexError, struct.error, etc."""
    source = _write_any(tmp_path / f"source.{fmt}", fmt, options, *meshes.box_mesh(2))
    original = source.read_bytes()
    rng = np.random.default_rng(1234)
    target = tmp_path / f"damaged.{fmt}"
    for trial in range(60):
        data = bytearray(original)
        if trial % 3 == 0:
            data = data[: int(rng.integers(1, len(data)))]
        else:
            positions = rng.integers(0, len(data), size=int(rng.integers(1, 12)))
            for position in positions:
                data[position] = int(rng.integers(0, 256))
        target.write_bytes(bytes(data))
        for stage in (sniff, load_mesh):
            try:
                result = stage(target, fmt)
            except MeshFormatError as error:
                assert str(error)
                break
            if stage is load_mesh:
                assert_valid_loaded(result)


def test_sniff_takes_milliseconds_on_a_2_gb_file(tmp_path):
    vertex_count = 100_000_000  # 12 bytes each
    face_count = 63_000_000  # at least 13 bytes each
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {vertex_count}\nproperty float x\nproperty float y\nproperty float z\n"
        f"element face {face_count}\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    path = tmp_path / "huge.ply"
    with open(path, "wb") as stream:
        stream.write(header)
        stream.truncate(len(header) + vertex_count * 12 + face_count * 13)  # sparse file
    assert path.stat().st_size > 2 * 10**9
    started = time.perf_counter()
    sniff(path, "ply")
    assert time.perf_counter() - started < 0.2


# --------------------------------------------------------------------------- PLY round trips


@pytest.mark.parametrize(
    ("binary", "big_endian"),
    [(True, False), (True, True), (False, False)],
    ids=["binary_little_endian", "binary_big_endian", "ascii"],
)
def test_ply_round_trip_is_exact(tmp_path, binary, big_endian):
    vertices, faces = scan_like_box()
    path = meshes.write_ply(
        tmp_path / "box.ply", vertices, faces, binary=binary, big_endian=big_endian
    )
    sniff(path, "ply")
    mesh = load_mesh(path, "ply")
    assert_valid_loaded(mesh)
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)
    assert mesh.vertex_colors is None
    assert mesh.units is None
    assert mesh.notes == ()


def test_ply_double_coordinates_are_exact(tmp_path):
    vertices, faces = meshes.tube_mesh()
    vertices = vertices + 1e-9 * np.arange(len(vertices))[:, None]  # needs float64
    path = meshes.write_ply(tmp_path / "tube.ply", vertices, faces, coordinate_type="double")
    np.testing.assert_array_equal(load_mesh(path, "ply").vertices, vertices)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("alpha", [True, False])
def test_ply_uchar_vertex_colors(tmp_path, binary, alpha):
    vertices, faces = scan_like_box()
    colors = meshes.vertex_colors_for(vertices, alpha=alpha)
    path = meshes.write_ply(tmp_path / "c.ply", vertices, faces, colors, binary=binary)
    mesh = load_mesh(path, "ply")
    expected = meshes.vertex_colors_for(vertices, alpha=True)
    if not alpha:
        expected[:, 3] = 255
        assert any("alpha" in note for note in mesh.notes)
    np.testing.assert_array_equal(mesh.vertex_colors, expected)


@pytest.mark.parametrize("binary", [True, False])
def test_ply_float_vertex_colors(tmp_path, binary):
    vertices, faces = scan_like_box()
    colors8 = meshes.vertex_colors_for(vertices)
    path = meshes.write_ply(
        tmp_path / "c.ply", vertices, faces, colors8 / 255.0, binary=binary, color_type="float"
    )
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.vertex_colors, colors8)
    assert any("0-1 floating point" in note for note in mesh.notes)


def test_ply_ushort_colors_are_scaled(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    colors16 = np.tile([[0, 65535, 257 * 128, 65535]], (len(vertices), 1))
    path = meshes.write_ply(tmp_path / "c.ply", vertices, faces, colors16, color_type="ushort")
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.vertex_colors[0], [0, 255, 128, 255])


@pytest.mark.parametrize(
    ("count_type", "index_type", "face_property"),
    [
        ("uchar", "int", "vertex_indices"),
        ("uchar", "uint", "vertex_index"),
        ("int", "int", "vertex_indices"),
        ("ushort", "uint", "vertex_indices"),
        ("char", "int", "vertex_index"),
    ],
)
@pytest.mark.parametrize("binary", [True, False])
def test_ply_face_list_variants(tmp_path, count_type, index_type, face_property, binary):
    vertices, faces = scan_like_box()
    path = meshes.write_ply(
        tmp_path / "v.ply",
        vertices,
        faces,
        binary=binary,
        count_type=count_type,
        index_type=index_type,
        face_property=face_property,
    )
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.faces, faces)


def test_ply_extra_properties_are_ignored_and_noted(tmp_path):
    vertices, faces = scan_like_box()
    normals = np.tile([0.0, 0.0, 1.0], (len(vertices), 1))
    extras = {
        "nx": normals[:, 0],
        "ny": normals[:, 1],
        "nz": normals[:, 2],
        "quality": np.linspace(0, 1, len(vertices)),
    }
    path = meshes.write_ply(
        tmp_path / "x.ply",
        vertices,
        faces,
        meshes.vertex_colors_for(vertices),
        extra_vertex_properties=extras,
        extra_face_properties={"flags": np.arange(len(faces), dtype=float)},
    )
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)
    np.testing.assert_array_equal(mesh.vertex_colors, meshes.vertex_colors_for(vertices))
    assert "ignored vertex properties: nx, ny, nz, quality" in mesh.notes
    assert "ignored face properties: flags" in mesh.notes


@pytest.mark.parametrize("binary", [True, False])
def test_ply_quads_are_fan_triangulated_with_note(tmp_path, binary):
    vertices, quads = meshes.quad_box()
    path = meshes.write_ply(tmp_path / "q.ply", vertices, quads, binary=binary)
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.faces, meshes.fan_triangulate(quads))
    assert any("triangulated 6 quads into 12 triangles" in note for note in mesh.notes)


@pytest.mark.parametrize("binary", [True, False])
@pytest.mark.parametrize("count_type", ["uchar", "int"])
def test_ply_mixed_polygons_keep_face_order(tmp_path, binary, count_type):
    vertices, polygons = meshes.mixed_polygon_mesh()
    polygons = polygons * 5  # enough records to exercise the general reader
    path = meshes.write_ply(
        tmp_path / "m.ply", vertices, polygons, binary=binary, count_type=count_type
    )
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.faces, meshes.fan_triangulate(polygons))
    assert any("5 quads into 10 triangles" in note for note in mesh.notes)
    assert any("5 pentagons into 15 triangles" in note for note in mesh.notes)


def test_ply_mixed_polygons_with_face_extras_big_endian(tmp_path):
    vertices, polygons = meshes.mixed_polygon_mesh()
    path = meshes.write_ply(
        tmp_path / "m.ply",
        vertices,
        polygons,
        big_endian=True,
        index_type="uint",
        extra_face_properties={"quality": np.array([0.5, 1.5, 2.5])},
    )
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.faces, meshes.fan_triangulate(polygons))


def test_ply_elements_after_faces_are_ignored(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    path = meshes.write_ply(tmp_path / "e.ply", vertices, faces, binary=False)
    text = path.read_text().replace(
        "end_header", "element edge 2\nproperty int vertex1\nproperty int vertex2\nend_header"
    )
    path.write_text(text + "0 1\n1 2\n")
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.faces, faces)
    assert "ignored elements: edge (2)" in mesh.notes


def test_ply_with_crlf_header(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    path = meshes.write_ply(tmp_path / "crlf.ply", vertices, faces)
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    path.write_bytes(data[:end].replace(b"\n", b"\r\n") + data[end:])
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)


def test_ply_keeps_unreferenced_vertices_in_order(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    extra = np.array([[9.0, 9.0, 9.0], [-3.0, 2.0, 1.0]])
    all_vertices = np.concatenate([extra, vertices])
    path = meshes.write_ply(tmp_path / "u.ply", all_vertices, faces + 2)
    mesh = load_mesh(path, "ply")
    np.testing.assert_array_equal(mesh.vertices, all_vertices)


@pytest.mark.parametrize(
    ("comment", "expected"),
    [
        ("units mm", "mm"),
        ("Units: millimetres", "mm"),
        ("unit = cm", "cm"),
        ("scan units are meters", "m"),
        ("UNITS inches", "in"),
        ("generated by VCGLIB", None),
    ],
)
def test_ply_units_from_comments(tmp_path, comment, expected):
    path = meshes.write_ply(tmp_path / "u.ply", *meshes.box_mesh(1), comments=[comment])
    assert load_mesh(path, "ply").units == expected


def test_ply_unknown_unit_is_noted(tmp_path):
    path = meshes.write_ply(tmp_path / "u.ply", *meshes.box_mesh(1), comments=["units furlongs"])
    mesh = load_mesh(path, "ply")
    assert mesh.units is None
    assert any("furlongs" in note for note in mesh.notes)


# --------------------------------------------------------------------------- OBJ


@pytest.mark.parametrize("corner_style", ["plain", "vt", "vt_vn", "vn"])
def test_obj_round_trip_is_exact(tmp_path, corner_style):
    vertices, faces = meshes.box_mesh(3)
    vertices = vertices + np.random.default_rng(5).normal(scale=1e-3, size=vertices.shape)
    path = meshes.write_obj(tmp_path / "box.obj", vertices, faces, corner_style=corner_style)
    sniff(path, "obj")
    mesh = load_mesh(path, "obj")
    assert_valid_loaded(mesh)
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)
    assert mesh.vertex_colors is None


def test_obj_relative_indices(tmp_path):
    vertices, faces = meshes.tube_mesh()
    path = meshes.write_obj(tmp_path / "rel.obj", vertices, faces, relative_indices=True)
    assert "f -" in path.read_text()
    np.testing.assert_array_equal(load_mesh(path, "obj").faces, faces)


def test_obj_relative_indices_interleaved_with_vertices(tmp_path):
    path = tmp_path / "interleaved.obj"
    path.write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"
        "v 5 5 5\nv 6 5 5\nv 5 6 5\nf -3/1 -2/2 -1/3\nf 1 2 -1\n"
    )
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [3, 4, 5], [0, 1, 5]])


def test_obj_keeps_unreferenced_vertices_and_ignores_normals_uvs_materials(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    lonely = np.array([[7.0, 7.0, 7.0]])
    all_vertices = np.concatenate([vertices[:4], lonely, vertices[4:]])
    shifted = np.where(faces >= 4, faces + 1, faces)
    path = meshes.write_obj(
        tmp_path / "u.obj", all_vertices, shifted, corner_style="vt_vn", with_normals_and_uvs=True
    )
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.vertices, all_vertices)
    np.testing.assert_array_equal(mesh.faces, shifted)
    assert "ignored 9 texture coordinates (vt) and 9 normals (vn)" in mesh.notes
    assert "ignored materials (mtllib/usemtl)" in mesh.notes


def test_obj_quads_and_mixed_polygons(tmp_path):
    vertices, polygons = meshes.mixed_polygon_mesh()
    path = meshes.write_obj(tmp_path / "m.obj", vertices, polygons, corner_style="vt")
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.faces, meshes.fan_triangulate(polygons))
    assert any("1 quad into 2 triangles" in note for note in mesh.notes)


def test_obj_vertex_colors(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    colors8 = meshes.vertex_colors_for(vertices, alpha=False)
    path = meshes.write_obj(tmp_path / "c.obj", vertices, faces, colors=colors8 / 255.0)
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.vertex_colors[:, :3], colors8)
    assert (mesh.vertex_colors[:, 3] == 255).all()


def test_obj_tolerates_comments_blank_lines_crlf_and_indentation(tmp_path):
    path = tmp_path / "messy.obj"
    path.write_bytes(
        b"\xef\xbb\xbf# exported by hand\r\n\r\n"
        b"o thing\r\n  v 0 0 0  # origin\r\n\tv 1 0 0\r\nv 0 1 0\r\n"
        b"vn 0 0 1\r\ns off\r\ng side\r\nf 1//1 2//1 3//1 # the face\r\nl 1 2\r\n"
    )
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2]])


def test_obj_units_comment(tmp_path):
    path = meshes.write_obj(tmp_path / "u.obj", *meshes.box_mesh(1), comments=["Units: mm"])
    assert load_mesh(path, "obj").units == "mm"


# --------------------------------------------------------------------------- OFF


def test_off_round_trip_is_exact(tmp_path):
    vertices, faces = meshes.tube_mesh()
    path = meshes.write_off(tmp_path / "tube.off", vertices, faces, comments=["units cm"])
    sniff(path, "off")
    mesh = load_mesh(path, "off")
    assert_valid_loaded(mesh)
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)
    assert mesh.units == "cm"


def test_coff_colors(tmp_path):
    vertices, faces = meshes.box_mesh(2)
    colors = meshes.vertex_colors_for(vertices)
    path = meshes.write_off(tmp_path / "c.off", vertices, faces, colors)
    mesh = load_mesh(path, "off")
    np.testing.assert_array_equal(mesh.vertex_colors, colors)


def test_off_polygons_counts_on_keyword_line_and_face_colors(tmp_path):
    path = tmp_path / "q.off"
    path.write_text(
        "OFF 5 2 0\n# a comment\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\n0.5 0.5 1\n"
        "4 0 1 2 3 255 0 0\n3 0 1 4\n"
    )
    mesh = load_mesh(path, "off")
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    assert "ignored per-face colours" in mesh.notes


def test_off_face_index_past_end(tmp_path):
    path = tmp_path / "bad.off"
    path.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")
    with pytest.raises(MeshFormatError, match="vertex index 3"):
        load_mesh(path, "off")


# --------------------------------------------------------------------------- STL


@pytest.mark.parametrize("binary", [True, False])
def test_stl_round_trip_keeps_corners_per_triangle(tmp_path, binary):
    vertices, faces = scan_like_box()
    path = meshes.write_stl(tmp_path / "box.stl", vertices, faces, binary=binary)
    sniff(path, "stl")
    mesh = load_mesh(path, "stl")
    assert_valid_loaded(mesh)
    assert mesh.vertices.shape == (3 * len(faces), 3)
    np.testing.assert_array_equal(mesh.vertices, vertices[faces].reshape(-1, 3))
    np.testing.assert_array_equal(mesh.faces, np.arange(3 * len(faces)).reshape(-1, 3))
    assert any("3 vertices per face, not merged" in note for note in mesh.notes)


def test_empty_ascii_stl_has_no_faces(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_text("solid nothing\nendsolid nothing\n")
    sniff(path, "stl")
    with pytest.raises(MeshFormatError, match="contains no faces"):
        load_mesh(path, "stl")


# --------------------------------------------------------------------------- glTF / GLB


def _translation(x: float, y: float, z: float) -> np.ndarray:
    return trimesh.transformations.translation_matrix([x, y, z])


@pytest.mark.parametrize("fmt", ["glb", "gltf"])
def test_gltf_instances_are_flattened_with_node_transforms(tmp_path, fmt):
    box_vertices, box_faces = meshes.box_mesh(2)
    tube_vertices, tube_faces = meshes.tube_mesh()
    box_vertices, tube_vertices = float32_exact(box_vertices), float32_exact(tube_vertices)
    rotation = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])
    parts = [
        (box_vertices, box_faces, _translation(10, 0, 0)),
        (tube_vertices, tube_faces, rotation),
    ]
    writer = meshes.write_glb if fmt == "glb" else meshes.write_gltf
    path = writer(tmp_path / f"scene.{fmt}", parts)
    sniff(path, fmt)
    mesh = load_mesh(path, fmt)
    assert_valid_loaded(mesh)
    assert mesh.units == "m"
    assert any("flattened 2 glTF mesh instances" in note for note in mesh.notes)
    # node names part0, part1 are concatenated in name order
    expected_box = box_vertices + [10, 0, 0]
    expected_tube = tube_vertices @ rotation[:3, :3].T
    np.testing.assert_allclose(mesh.vertices[: len(box_vertices)], expected_box, atol=1e-12)
    np.testing.assert_allclose(mesh.vertices[len(box_vertices) :], expected_tube, atol=1e-12)
    np.testing.assert_array_equal(
        mesh.faces, np.concatenate([box_faces, tube_faces + len(box_vertices)])
    )


def test_glb_vertex_colors_and_uncoloured_instances(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    colors = meshes.vertex_colors_for(vertices)
    path = meshes.write_glb(
        tmp_path / "c.glb",
        [(vertices, faces, None, colors), (vertices, faces, _translation(3, 0, 0))],
    )
    mesh = load_mesh(path, "glb")
    np.testing.assert_array_equal(mesh.vertex_colors[:8], colors)
    assert (mesh.vertex_colors[8:] == 255).all()
    assert any("white" in note for note in mesh.notes)


def test_glb_mirrored_instance_keeps_outward_winding(tmp_path):
    vertices, faces = meshes.box_mesh(1)
    mirror = np.diag([-1.0, 1.0, 1.0, 1.0])
    path = meshes.write_glb(tmp_path / "m.glb", [(vertices, faces, mirror)])
    mesh = load_mesh(path, "glb")
    assert any("reversed the triangle winding" in note for note in mesh.notes)
    reference = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    assert reference.volume > 0  # outward normals give a positive signed volume


# --------------------------------------------------------------------------- real scans


@requires_real_scans
@pytest.mark.parametrize(
    ("name", "fmt", "vertex_count", "face_count"),
    [
        ("3dhop_laurana.ply", "ply", 25_160, 50_000),
        ("odedstein_lionstatue.obj", "obj", 31_825, 63_338),
        ("odedstein_demosthenes_lowres.obj", "obj", 8_394, 16_719),
    ],
)
def test_real_scans_load_with_exact_counts(name, fmt, vertex_count, face_count):
    path = REAL_SCANS / name
    sniff(path, fmt)
    mesh = load_mesh(path, fmt)
    assert_valid_loaded(mesh)
    assert mesh.vertices.shape == (vertex_count, 3)
    assert mesh.faces.shape == (face_count, 3)


@requires_real_scans
def test_real_ply_matches_trimesh_and_has_colors():
    path = REAL_SCANS / "3dhop_laurana.ply"
    mesh = load_mesh(path, "ply")
    reference = trimesh.load(path, process=False)
    np.testing.assert_array_equal(mesh.vertices, reference.vertices)
    np.testing.assert_array_equal(mesh.faces, reference.faces)
    np.testing.assert_array_equal(mesh.vertex_colors, reference.visual.vertex_colors)
    assert "ignored vertex properties: nx, ny, nz" in mesh.notes


@requires_real_scans
def test_real_obj_matches_a_naive_line_parser():
    path = REAL_SCANS / "odedstein_demosthenes_lowres.obj"
    vertices, faces = [], []
    for line in path.read_text().splitlines():
        tokens = line.split()
        if tokens and tokens[0] == "v":
            vertices.append([float(t) for t in tokens[1:4]])
        elif tokens and tokens[0] == "f":
            faces.append([int(t.split("/")[0]) - 1 for t in tokens[1:]])
    mesh = load_mesh(path, "obj")
    np.testing.assert_array_equal(mesh.vertices, vertices)
    np.testing.assert_array_equal(mesh.faces, faces)


# --------------------------------------------------------------------------- textures


def _upper_and_lower_colours(loaded, axis: int = 2):  # type: ignore[no-untyped-def]
    colours = loaded.vertex_colors[:, :3].astype(float)
    up = loaded.vertices[:, axis]
    return colours[up > 0.5].mean(axis=0), colours[up < -0.5].mean(axis=0)


def test_a_zipped_obj_keeps_its_texture_as_vertex_colours(tmp_path):
    path = meshes.write_textured_obj_zip(tmp_path / "scan.zip")
    assert format_from_filename("scan.zip") == "zip"
    sniff(path, "zip")
    loaded = load_mesh(path, "zip")
    sphere = meshes.textured_sphere()
    assert loaded.vertices.shape == sphere.vertices.shape and len(loaded.faces) == len(sphere.faces)
    upper, lower = _upper_and_lower_colours(loaded)
    np.testing.assert_allclose(upper, [255, 0, 0], atol=1)
    np.testing.assert_allclose(lower, [0, 0, 255], atol=1)
    assert any("baked into vertex colours" in note for note in loaded.notes)


def test_a_zipped_obj_without_its_image_loads_without_colours(tmp_path):
    path = meshes.write_textured_obj_zip(tmp_path / "scan.zip", with_texture=False)
    loaded = load_mesh(path, "zip")
    assert loaded.vertex_colors is None
    assert any("no texture image" in note or "could not be read" in note for note in loaded.notes)


def test_a_zip_must_hold_one_obj_and_stay_within_bounds(tmp_path, monkeypatch):
    import zipfile

    from workers.geometry.mesh_io import archive

    two = meshes.write_textured_obj_zip(tmp_path / "two.zip", extra_obj=True)
    with pytest.raises(MeshFormatError, match="exactly one .obj"):
        load_mesh(two, "zip")
    none = tmp_path / "none.zip"
    with zipfile.ZipFile(none, "w") as z:
        z.writestr("readme.txt", "hello")
    with pytest.raises(MeshFormatError, match="exactly one .obj"):
        load_mesh(none, "zip")
    monkeypatch.setattr(archive, "MAX_UNPACKED_BYTES", 1000)
    with pytest.raises(MeshFormatError, match="unpacks to"):
        load_mesh(meshes.write_textured_obj_zip(tmp_path / "big.zip"), "zip")
    not_zip = meshes.write_ply(tmp_path / "box.zip", *meshes.box_mesh(1))
    with pytest.raises(MeshFormatError, match="not a zip archive"):
        sniff(not_zip, "zip")


def test_a_textured_glb_bakes_its_base_colour_texture(tmp_path):
    loaded = load_mesh(meshes.write_textured_glb(tmp_path / "tex.glb"), "glb")
    assert loaded.vertex_colors is not None
    # trimesh writes the sphere's z as it is: the red half is still z > 0
    upper, lower = _upper_and_lower_colours(loaded)
    np.testing.assert_allclose(upper, [255, 0, 0], atol=1)
    np.testing.assert_allclose(lower, [0, 0, 255], atol=1)
    assert any("baked the base colour texture" in note for note in loaded.notes)
