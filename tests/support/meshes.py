"""Synthetic meshes and mesh files, well-formed and malformed, for tests.

Shapes are returned as ``(vertices, faces)`` pairs: ``vertices`` is ``(n, 3)
float64`` and ``faces`` is ``(m, k) int64`` (0-based; ``k == 3`` for
triangles) or, for mixed polygons, a list of index sequences.

Writers produce files byte by byte with numpy/struct (glTF via trimesh) and
never use the project's own reader, so round-trip tests are meaningful. Each
writer takes the target path first and returns it as a :class:`pathlib.Path`.

The ``write_*`` functions for malformed files each produce one specific
defect; :func:`malformed_cases` builds all of them in a directory together
with the stage that must reject them and a fragment of the expected message.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

Faces = np.ndarray | Sequence[Sequence[int]]

# --------------------------------------------------------------------------- shapes


def box_mesh(
    divisions: int = 1, size: Sequence[float] = (1.0, 1.0, 1.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Closed, outward-oriented box triangulated on a regular grid.

    Parameters
    ----------
    divisions : int
        Grid cells along every edge of the box (1 gives 8 vertices, 12 faces).
    size : sequence of 3 floats
        Box extent; the box spans ``[0, size]`` on each axis.

    Returns
    -------
    vertices : (n, 3) float64
        ``n = 6 * divisions**2 + 2``.
    faces : (m, 3) int64
        ``m = 12 * divisions**2``; watertight, one component.
    """
    d = int(divisions)
    lattice = np.stack(np.meshgrid(*[np.arange(d + 1)] * 3, indexing="ij"), axis=-1)
    on_surface = ((lattice == 0) | (lattice == d)).any(axis=-1)
    index_of = np.full(on_surface.shape, -1, dtype=np.int64)
    index_of[on_surface] = np.arange(int(on_surface.sum()))
    vertices = lattice[on_surface].astype(np.float64) / d * np.asarray(size, dtype=np.float64)

    faces = []
    cells = np.arange(d)
    u, v = (a.ravel() for a in np.meshgrid(cells, cells, indexing="ij"))
    for axis in range(3):
        for level in (0, d):
            corners = []
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                point = [None, None, None]
                others = [a for a in range(3) if a != axis]
                point[axis] = np.full(u.shape, level)
                point[others[0]] = u + du
                point[others[1]] = v + dv
                corners.append(index_of[point[0], point[1], point[2]])
            a, b, c, e = corners
            faces.append(np.stack([a, b, c], axis=1))
            faces.append(np.stack([a, c, e], axis=1))
    faces = np.concatenate(faces)
    return vertices, _orient_outward(vertices, faces, vertices.mean(axis=0))


def _orient_outward(vertices: np.ndarray, faces: np.ndarray, center: np.ndarray) -> np.ndarray:
    """Flip faces of a convex shape whose normal points towards ``center``."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    normals = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normals, a - center) < 0
    faces = faces.copy()
    faces[inward] = faces[inward][:, ::-1]
    return faces


def quad_box() -> tuple[np.ndarray, np.ndarray]:
    """Unit cube as 8 vertices and 6 outward quads, ``(6, 4) int64``."""
    vertices = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    quads = np.array(
        [
            [0, 1, 3, 2],  # x = 0
            [4, 6, 7, 5],  # x = 1
            [0, 4, 5, 1],  # y = 0
            [2, 3, 7, 6],  # y = 1
            [0, 2, 6, 4],  # z = 0
            [1, 5, 7, 3],  # z = 1
        ],
        dtype=np.int64,
    )
    return vertices, quads


def tube_mesh(
    segments: int = 12, rings: int = 3, radius: float = 1.0, height: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Open cylinder (no caps) along z: two boundary loops of ``segments`` edges each.

    Returns
    -------
    vertices : (segments * (rings + 1), 3) float64
    faces : (2 * segments * rings, 3) int64
    """
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    levels = np.linspace(0.0, height, rings + 1)
    ring_xy = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    vertices = np.concatenate([np.column_stack([ring_xy, np.full(segments, z)]) for z in levels])
    ring, seg = (
        a.ravel() for a in np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    )
    a = ring * segments + seg
    b = ring * segments + (seg + 1) % segments
    c = b + segments
    e = a + segments
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)]).astype(np.int64)
    return vertices, faces


def two_boxes(gap: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Two disjoint unit boxes side by side along x (16 vertices, 24 faces)."""
    vertices, faces = box_mesh(1)
    shifted = vertices + [1.0 + gap, 0.0, 0.0]
    return np.concatenate([vertices, shifted]), np.concatenate([faces, faces + len(vertices)])


def fin_mesh() -> tuple[np.ndarray, np.ndarray]:
    """Three triangles sharing the edge 0-1: exactly one non-manifold edge, 6 boundary edges."""
    vertices = np.array([[0, 0, 0], [0, 0, 1], [1, 0, 0], [-1, 0, 0], [0, 1, 0]], dtype=np.float64)
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]], dtype=np.int64)
    return vertices, faces


def mixed_polygon_mesh() -> tuple[np.ndarray, list[list[int]]]:
    """A strip of one triangle, one quad and one pentagon (7 triangles after fan triangulation)."""
    vertices = np.array(
        [
            [0, 0, 0],
            [1, 0, 0],
            [0, 1, 0],
            [1, 1, 0],
            [2, 0, 0],
            [2, 1, 0],
            [3, 0.5, 0],
            [2.5, 1.5, 0],
        ],
        dtype=np.float64,
    )
    faces = [[0, 1, 2], [1, 4, 5, 3], [4, 6, 7, 5, 3]]
    return vertices, faces


def vertex_colors_for(vertices: np.ndarray, alpha: bool = True) -> np.ndarray:
    """Deterministic distinct RGBA (or RGB) ``uint8`` colours, one row per vertex."""
    count = len(vertices)
    index = np.arange(count)
    colors = np.stack(
        [(index * 37) % 256, (index * 91 + 13) % 256, (index * 53 + 101) % 256, 255 - index % 7],
        axis=1,
    ).astype(np.uint8)
    return colors if alpha else colors[:, :3]


def fan_triangulate(faces: Faces) -> np.ndarray:
    """Reference fan triangulation ``(v0, vi, vi+1)`` of polygons, as ``(m, 3) int64``."""
    triangles = [
        (polygon[0], polygon[i], polygon[i + 1])
        for polygon in _polygons(faces)
        for i in range(1, len(polygon) - 1)
    ]
    return np.array(triangles, dtype=np.int64).reshape(-1, 3)


def _polygons(faces: Faces) -> list[list[int]]:
    return [list(map(int, face)) for face in faces]


# --------------------------------------------------------------------------- writers

_PLY_TYPE_CODES = {
    "char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2",
    "int": "i4", "uint": "u4", "float": "f4", "double": "f8",
}  # fmt: skip


def write_ply(
    path: str | Path,
    vertices: np.ndarray,
    faces: Faces,
    colors: np.ndarray | None = None,
    *,
    binary: bool = True,
    big_endian: bool = False,
    coordinate_type: str = "float",
    color_type: str = "uchar",
    count_type: str = "uchar",
    index_type: str = "int",
    face_property: str = "vertex_indices",
    extra_vertex_properties: dict[str, np.ndarray] | None = None,
    extra_face_properties: dict[str, np.ndarray] | None = None,
    comments: Iterable[str] = (),
) -> Path:
    """Write a PLY file (ASCII or binary, either byte order).

    Parameters
    ----------
    path : str or Path
        Target file.
    vertices : (n, 3) array
        Coordinates, written as ``coordinate_type`` (``"float"`` or ``"double"``).
    faces : (m, k) int array or list of int sequences
        0-based polygons; ragged lists give mixed polygon sizes. ``None`` or
        an empty list writes no face element (a point cloud).
    colors : (n, 3) or (n, 4) array, optional
        Written as ``red green blue [alpha]`` of ``color_type``: ``"uchar"``
        expects 0..255, ``"float"`` expects 0..1.
    binary, big_endian : bool
        Encoding: ASCII, ``binary_little_endian`` or ``binary_big_endian``.
    count_type, index_type : str
        PLY types of the face list's length and indices.
    face_property : str
        Name of the face list, ``"vertex_indices"`` or ``"vertex_index"``.
    extra_vertex_properties, extra_face_properties : dict of name -> (n,) float array
        Extra scalar properties (written as ``float``) to be ignored by readers.
    comments : iterable of str
        Header ``comment`` lines, e.g. ``"units mm"``.
    """
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    polygons = [] if faces is None else _polygons(faces)
    order = ">" if big_endian else "<"
    vertex_fields = [(axis, order + _PLY_TYPE_CODES[coordinate_type]) for axis in "xyz"]
    vertex_columns: list[np.ndarray] = [vertices[:, i] for i in range(3)]
    for name, values in (extra_vertex_properties or {}).items():
        vertex_fields.append((name, order + "f4"))
        vertex_columns.append(np.asarray(values))
    if colors is not None:
        colors = np.asarray(colors)
        for channel, name in zip(colors.T, ("red", "green", "blue", "alpha"), strict=False):
            vertex_fields.append((name, order + _PLY_TYPE_CODES[color_type]))
            vertex_columns.append(channel)
    face_extras = extra_face_properties or {}

    lines = ["ply", f"format {_ply_encoding(binary, big_endian)} 1.0"]
    lines += [f"comment {comment}" for comment in comments]
    lines.append(f"element vertex {len(vertices)}")
    type_names = {code: name for name, code in _PLY_TYPE_CODES.items()}
    lines += [f"property {type_names[code[1:]]} {name}" for name, code in vertex_fields]
    if polygons:
        lines.append(f"element face {len(polygons)}")
        lines.append(f"property list {count_type} {index_type} {face_property}")
        lines += [f"property float {name}" for name in face_extras]
    lines.append("end_header")
    header = ("\n".join(lines) + "\n").encode("ascii")

    if not binary:
        body = []
        for row in zip(*vertex_columns, strict=True):
            body.append(" ".join(_format_number(value) for value in row))
        for i, polygon in enumerate(polygons):
            extras = [_format_number(values[i]) for values in face_extras.values()]
            body.append(" ".join([str(len(polygon)), *map(str, polygon), *extras]))
        path.write_bytes(header + ("\n".join(body) + "\n").encode("ascii"))
        return path

    records = np.empty(len(vertices), dtype=np.dtype(vertex_fields))
    for (name, _), column in zip(vertex_fields, vertex_columns, strict=True):
        records[name] = column
    chunks = [header, records.tobytes()]
    count_code = order + _PLY_TYPE_CODES[count_type]
    index_code = order + _PLY_TYPE_CODES[index_type]
    for i, polygon in enumerate(polygons):
        chunks.append(np.array([len(polygon)], dtype=count_code).tobytes())
        chunks.append(np.array(polygon, dtype=index_code).tobytes())
        for values in face_extras.values():
            chunks.append(np.array([values[i]], dtype=order + "f4").tobytes())
    path.write_bytes(b"".join(chunks))
    return path


def _ply_encoding(binary: bool, big_endian: bool) -> str:
    if not binary:
        return "ascii"
    return "binary_big_endian" if big_endian else "binary_little_endian"


def _format_number(value: float) -> str:
    value = float(value)
    return str(int(value)) if value.is_integer() else repr(value)


def write_obj(
    path: str | Path,
    vertices: np.ndarray,
    faces: Faces,
    *,
    colors: np.ndarray | None = None,
    corner_style: str = "plain",
    relative_indices: bool = False,
    comments: Iterable[str] = (),
    with_normals_and_uvs: bool = False,
) -> Path:
    """Write a Wavefront OBJ file.

    Parameters
    ----------
    vertices : (n, 3) array
        Written as ``v x y z`` lines with full float precision (``repr``).
    faces : (m, k) int array or list of int sequences
        0-based polygons, written 1-based (or relative, see below).
    colors : (n, 3) float array in 0..1, optional
        Appended to each ``v`` line (the common ``v x y z r g b`` extension).
    corner_style : {"plain", "vt", "vt_vn", "vn"}
        Corner syntax: ``7``, ``7/7``, ``7/7/7`` or ``7//7``.
    relative_indices : bool
        Write negative indices relative to the vertices defined so far; every
        face is then written right after all vertices.
    comments : iterable of str
        ``#`` comment lines at the top, e.g. ``"units mm"``.
    with_normals_and_uvs : bool
        Also write one ``vt`` and one ``vn`` line per vertex, plus an
        ``mtllib``/``usemtl`` pair, all of which readers should ignore.
    """
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    lines = [f"# {comment}" for comment in comments]
    if with_normals_and_uvs:
        lines += ["mtllib scan.mtl", "o scan"]
    for i, vertex in enumerate(vertices):
        values = [repr(float(c)) for c in vertex]
        if colors is not None:
            values += [repr(float(c)) for c in colors[i]]
        lines.append("v " + " ".join(values))
        if with_normals_and_uvs:
            lines.append(f"vt {i % 2} {i % 3 / 2}")
            lines.append("vn 0 0 1")
    if with_normals_and_uvs:
        lines.append("usemtl stone")
    vertex_count = len(vertices)
    for polygon in _polygons(faces):
        corners = []
        for index in polygon:
            number = index - vertex_count if relative_indices else index + 1
            corners.append(_obj_corner(number, corner_style))
        lines.append("f " + " ".join(corners))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def _obj_corner(number: int, style: str) -> str:
    return {
        "plain": f"{number}",
        "vt": f"{number}/{number}",
        "vt_vn": f"{number}/{number}/{number}",
        "vn": f"{number}//{number}",
    }[style]


def write_off(
    path: str | Path,
    vertices: np.ndarray,
    faces: Faces,
    colors: np.ndarray | None = None,
    *,
    comments: Iterable[str] = (),
) -> Path:
    """Write an OFF file, or a COFF file when ``colors`` (``(n, 3|4) uint8``) is given."""
    path = Path(path)
    vertices = np.asarray(vertices, dtype=np.float64)
    polygons = _polygons(faces)
    lines = ["COFF" if colors is not None else "OFF"]
    lines += [f"# {comment}" for comment in comments]
    lines.append(f"{len(vertices)} {len(polygons)} 0")
    for i, vertex in enumerate(vertices):
        values = [repr(float(c)) for c in vertex]
        if colors is not None:
            values += [str(int(c)) for c in colors[i]]
        lines.append(" ".join(values))
    for polygon in polygons:
        lines.append(" ".join(map(str, [len(polygon), *polygon])))
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def write_stl(
    path: str | Path, vertices: np.ndarray, faces: np.ndarray, *, binary: bool = True
) -> Path:
    """Write triangles ``(m, 3)`` as a binary or ASCII STL (corners stored per triangle)."""
    path = Path(path)
    corners = np.asarray(vertices, dtype=np.float64)[np.asarray(faces)]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)
    if binary:
        records = np.zeros(
            len(corners), dtype=[("n", "<f4", (3,)), ("v", "<f4", (3, 3)), ("a", "<u2")]
        )
        records["n"] = normals
        records["v"] = corners
        header = b"binary STL written by tests.support.meshes".ljust(80, b" ")
        path.write_bytes(header + struct.pack("<I", len(corners)) + records.tobytes())
        return path
    lines = ["solid test"]
    for normal, triangle in zip(normals, corners, strict=True):
        lines.append("  facet normal " + " ".join(repr(float(c)) for c in normal))
        lines.append("    outer loop")
        lines += ["      vertex " + " ".join(repr(float(c)) for c in corner) for corner in triangle]
        lines.append("    endloop")
        lines.append("  endfacet")
    lines.append("endsolid test")
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path


def _scene(parts: Sequence[tuple]):
    """trimesh Scene from ``(vertices, faces[, transform[, colors]])`` parts, nodes 'part0'..."""
    import trimesh

    scene = trimesh.Scene()
    for i, part in enumerate(parts):
        vertices, faces = part[0], part[1]
        transform = part[2] if len(part) > 2 and part[2] is not None else np.eye(4)
        colors = part[3] if len(part) > 3 else None
        mesh = trimesh.Trimesh(vertices, faces, vertex_colors=colors, process=False)
        scene.add_geometry(
            mesh, node_name=f"part{i}", geom_name=f"geometry{i}", transform=transform
        )
    return scene


def write_glb(path: str | Path, parts: Sequence[tuple]) -> Path:
    """Write a GLB with one node per part.

    Parameters
    ----------
    parts : sequence of tuples
        ``(vertices, faces)``, optionally followed by a 4x4 node ``transform``
        and ``(n, 4) uint8`` vertex colours. Node ``i`` is named ``part{i}``.
    """
    path = Path(path)
    path.write_bytes(_scene(parts).export(file_type="glb"))
    return path


def write_gltf(path: str | Path, parts: Sequence[tuple]) -> Path:
    """Write a self-contained ``.gltf`` (buffers embedded as base64 ``data:`` URIs)."""
    import trimesh

    path = Path(path)
    files = trimesh.exchange.gltf.export_gltf(_scene(parts), embed_buffers=True)
    path.write_bytes(files["model.gltf"])
    return path


def write_glb_raw(path: str | Path, document: dict, binary_chunk: bytes = b"") -> Path:
    """Write a GLB container around an arbitrary glTF JSON ``document`` (for malformed cases)."""
    path = Path(path)
    json_chunk = json.dumps(document).encode("utf-8")
    json_chunk += b" " * (-len(json_chunk) % 4)
    chunks = struct.pack("<II", len(json_chunk), 0x4E4F534A) + json_chunk
    if binary_chunk:
        binary_chunk += b"\x00" * (-len(binary_chunk) % 4)
        chunks += struct.pack("<II", len(binary_chunk), 0x004E4942) + binary_chunk
    path.write_bytes(b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks)
    return path


# --------------------------------------------------------------------------- malformed files

_FOREIGN_HEADS = {
    "png": b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + b"\x00\x00\x00\x10" * 2 + b"\x08\x02\x00",
    "jpeg": b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00",
    "gif": b"GIF89a\x10\x00\x10\x00\x80\x00\x00\xff\xff\xff\x00\x00\x00",
    "pdf": b"%PDF-1.7\n%\xe2\xe3\xcf\xd3\n1 0 obj\n<< /Type /Catalog >>\nendobj\n",
    "zip": b"PK\x03\x04\x14\x00\x00\x00\x08\x00scan.ply",
}


def write_foreign_file(path: str | Path, kind: str) -> Path:
    """Write the start of a non-mesh file (``"png"``, ``"jpeg"``, ``"gif"``, ``"pdf"``, ``"zip"``).

    Name it with a mesh extension to simulate e.g. a photo renamed ``.ply``.
    """
    path = Path(path)
    path.write_bytes(_FOREIGN_HEADS[kind] + bytes(range(256)) * 4)
    return path


def write_png_renamed_ply(path: str | Path) -> Path:
    """A PNG image saved under a ``.ply`` name."""
    return write_foreign_file(path, "png")


def write_empty_file(path: str | Path) -> Path:
    """A zero-byte file."""
    path = Path(path)
    path.write_bytes(b"")
    return path


def write_truncated_binary_ply(path: str | Path, keep_fraction: float = 0.6) -> Path:
    """A valid binary PLY box cut off after ``keep_fraction`` of its bytes (header kept)."""
    path = Path(path)
    vertices, faces = box_mesh(3)
    write_ply(path, vertices, faces)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep_fraction)])
    return path


def write_ply_header_with_vertex_count(
    path: str | Path, vertex_count: int, *, binary: bool = True
) -> Path:
    """A small PLY whose header announces ``vertex_count`` vertices (e.g. ``10**12``).

    The body holds one triangle's worth of data, so any large count is a lie.
    """
    path = Path(path)
    encoding = _ply_encoding(binary, False)
    header = (
        f"ply\nformat {encoding} 1.0\nelement vertex {vertex_count}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
    ).encode("ascii")
    if binary:
        body = np.zeros(9, "<f4").tobytes() + b"\x03" + np.arange(3, dtype="<i4").tobytes()
    else:
        body = b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"
    path.write_bytes(header + body)
    return path


def write_ply_with_header(path: str | Path, header_lines: Sequence[str], body: bytes = b"") -> Path:
    """A PLY file with exactly the given header lines (``end_header`` not added) and body."""
    path = Path(path)
    path.write_bytes(("\n".join(header_lines) + "\n").encode("ascii") + body)
    return path


def write_ply_without_end_header(path: str | Path) -> Path:
    """A PLY header that never ends."""
    return write_ply_with_header(
        path, ["ply", "format ascii 1.0", "element vertex 3", "property float x"]
    )


def write_ply_with_unknown_type(path: str | Path) -> Path:
    """A PLY header declaring a property of the non-existent type ``float128``."""
    return write_ply_with_header(
        path,
        ["ply", "format ascii 1.0", "element vertex 1", "property float128 x", "end_header"],
        b"0\n",
    )


def write_ply_with_bad_format_line(path: str | Path) -> Path:
    """A PLY header with ``format binary 1.0`` (no byte order)."""
    return write_ply_with_header(
        path,
        ["ply", "format binary 1.0", "element vertex 1", "property float x", "end_header"],
        b"\x00" * 4,
    )


def write_ply_without_vertex_element(path: str | Path) -> Path:
    """A PLY header with only a face element."""
    return write_ply_with_header(
        path,
        [
            "ply",
            "format ascii 1.0",
            "element face 1",
            "property list uchar int vertex_indices",
            "end_header",
        ],
        b"3 0 1 2\n",
    )


def write_ply_with_nan(path: str | Path, bad_vertices: Sequence[int] = (5, 9)) -> Path:
    """A binary PLY box whose listed vertices have NaN (first) and +inf (others) coordinates."""
    vertices, faces = box_mesh(2)
    vertices = vertices.copy()
    for i, index in enumerate(bad_vertices):
        vertices[index, i % 3] = np.nan if i == 0 else np.inf
    return write_ply(path, vertices, faces)


def write_ply_with_face_index_past_end(path: str | Path, bad_index: int = 99) -> Path:
    """A binary PLY box (26 vertices) whose face 7 refers to vertex ``bad_index``."""
    vertices, faces = box_mesh(2)
    faces = faces.copy()
    faces[7, 1] = bad_index
    return write_ply(path, vertices, faces)


def write_ply_with_negative_index(path: str | Path) -> Path:
    """A binary PLY box whose face 3 refers to vertex -1."""
    vertices, faces = box_mesh(2)
    faces = faces.copy()
    faces[3, 2] = -1
    return write_ply(path, vertices, faces)


def write_point_cloud_ply(path: str | Path) -> Path:
    """A binary PLY with vertices only (no face element)."""
    vertices, _ = box_mesh(2)
    return write_ply(path, vertices, None)


def write_obj_point_cloud(path: str | Path) -> Path:
    """An OBJ with ``v`` lines only."""
    vertices, _ = box_mesh(1)
    return write_obj(path, vertices, [])


def write_obj_with_index_past_end(path: str | Path) -> Path:
    """An OBJ box (8 vertices) whose last face refers to vertex 42 (1-based)."""
    path = write_obj(path, *box_mesh(1))
    text = path.read_text().rstrip("\n").rsplit("\n", 1)
    path.write_text(text[0] + "\nf 1 2 42\n")
    return path


def write_obj_with_garbled_number(path: str | Path) -> Path:
    """An OBJ whose second vertex uses a decimal comma (``1,5``)."""
    path = Path(path)
    path.write_text("v 0 0 0\nv 1,5 0 0\nv 0 1 0\nf 1 2 3\n")
    return path


def write_binary_garbage_obj(path: str | Path) -> Path:
    """Random binary bytes named ``.obj``."""
    path = Path(path)
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    return path


def write_stl_with_wrong_size(path: str | Path, extra_bytes: int = -20) -> Path:
    """A binary STL box with ``extra_bytes`` appended (or removed, if negative)."""
    path = write_stl(path, *box_mesh(1))
    data = path.read_bytes()
    path.write_bytes(data + b"\x00" * extra_bytes if extra_bytes > 0 else data[:extra_bytes])
    return path


def write_glb_with_bad_magic(path: str | Path) -> Path:
    """A GLB whose first four bytes are ``gltf`` instead of ``glTF``."""
    path = write_glb(path, [box_mesh(1)])
    data = path.read_bytes()
    path.write_bytes(b"gltf" + data[4:])
    return path


def write_glb_with_version(path: str | Path, version: int = 1) -> Path:
    """A GLB container declaring glTF ``version``."""
    path = write_glb(path, [box_mesh(1)])
    data = bytearray(path.read_bytes())
    data[4:8] = struct.pack("<I", version)
    path.write_bytes(bytes(data))
    return path


def write_glb_with_wrong_length(path: str | Path) -> Path:
    """A GLB cut short by 16 bytes (its declared length no longer matches)."""
    path = write_glb(path, [box_mesh(1)])
    path.write_bytes(path.read_bytes()[:-16])
    return path


def write_glb_without_mesh(path: str | Path) -> Path:
    """A valid GLB holding a scene with one empty node and no meshes."""
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "empty"}],
    }
    return write_glb_raw(path, document)


def write_glb_with_points_only(path: str | Path) -> Path:
    """A valid GLB whose only mesh primitive is a point set (mode 0)."""
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype="<f4")
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "mode": 0}]}],
        "buffers": [{"byteLength": points.nbytes}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": points.nbytes}],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": 3,
                "type": "VEC3",
                "min": [0, 0, 0],
                "max": [1, 1, 0],
            }
        ],
    }
    return write_glb_raw(path, document, points.tobytes())


def write_gltf_with_external_buffer(path: str | Path) -> Path:
    """A ``.gltf`` whose buffer lives in a separate ``scan.bin`` (not written)."""
    path = write_gltf(path, [box_mesh(1)])
    document = json.loads(path.read_text())
    for buffer in document["buffers"]:
        buffer["uri"] = "scan.bin"
    path.write_text(json.dumps(document))
    return path


def write_gltf_with_bad_base64(path: str | Path) -> Path:
    """A ``.gltf`` whose embedded buffer is not valid base64."""
    path = write_gltf(path, [box_mesh(1)])
    document = json.loads(path.read_text())
    document["buffers"][0]["uri"] = "data:application/octet-stream;base64,@@@not*base64@@@"
    path.write_text(json.dumps(document))
    return path


class MalformedCase(NamedTuple):
    """A malformed file, the stage that must reject it and a fragment of the message."""

    path: Path
    fmt: str  # the format the file claims to be (its extension)
    stage: str  # "sniff" (rejected at upload) or "load" (rejected when fully read)
    message_fragment: str  # case-insensitive substring of the MeshFormatError message


def malformed_cases(directory: str | Path) -> dict[str, MalformedCase]:
    """Write every malformed file into ``directory`` and describe how it must fail.

    Files rejected at stage ``"sniff"`` are rejected by ``load_mesh`` too.
    """
    directory = Path(directory)

    def case(name, ext, stage, fragment, writer, *args):
        path = writer(directory / f"{name}.{ext}", *args)
        return name, MalformedCase(path, ext, stage, fragment)

    entries = [
        case("empty_ply", "ply", "sniff", "empty", write_empty_file),
        case("empty_obj", "obj", "sniff", "empty", write_empty_file),
        case("empty_stl", "stl", "sniff", "empty", write_empty_file),
        case("empty_off", "off", "sniff", "empty", write_empty_file),
        case("empty_glb", "glb", "sniff", "empty", write_empty_file),
        case("empty_gltf", "gltf", "sniff", "empty", write_empty_file),
        case("png_as_ply", "ply", "sniff", "looks like a PNG image, not a PLY file",
             write_png_renamed_ply),
        case("jpeg_as_obj", "obj", "sniff", "JPEG image", write_foreign_file, "jpeg"),
        case("zip_as_stl", "stl", "sniff", "ZIP archive", write_foreign_file, "zip"),
        case("pdf_as_glb", "glb", "sniff", "PDF document", write_foreign_file, "pdf"),
        case("gif_as_off", "off", "sniff", "GIF image", write_foreign_file, "gif"),
        case("png_as_gltf", "gltf", "sniff", "PNG image", write_foreign_file, "png"),
        case("ply_without_end_header", "ply", "sniff", "end_header", write_ply_without_end_header),
        case("ply_unknown_type", "ply", "sniff", "float128", write_ply_with_unknown_type),
        case("ply_bad_format_line", "ply", "sniff", "format", write_ply_with_bad_format_line),
        case("ply_without_vertex_element", "ply", "sniff", "no 'vertex' element",
             write_ply_without_vertex_element),
        case("ply_absurd_vertex_count", "ply", "sniff", "1,000,000,000,000 vertices",
             write_ply_header_with_vertex_count, 10**12),
        case("ply_truncated", "ply", "sniff", "truncated", write_truncated_binary_ply),
        case("ply_point_cloud", "ply", "sniff", "contains no faces", write_point_cloud_ply),
        case("ply_nan", "ply", "load", "NaN or infinite", write_ply_with_nan),
        case("ply_index_past_end", "ply", "load", "vertex index 99",
             write_ply_with_face_index_past_end),
        case("ply_negative_index", "ply", "load", "negative", write_ply_with_negative_index),
        case("obj_binary_garbage", "obj", "sniff", "binary", write_binary_garbage_obj),
        case("obj_point_cloud", "obj", "load", "contains no faces", write_obj_point_cloud),
        case("obj_index_past_end", "obj", "load", "vertex 42", write_obj_with_index_past_end),
        case("obj_garbled_number", "obj", "load", "'1,5'", write_obj_with_garbled_number),
        case("stl_wrong_size", "stl", "sniff", "binary STL", write_stl_with_wrong_size),
        case("glb_bad_magic", "glb", "sniff", "not a GLB file", write_glb_with_bad_magic),
        case("glb_version_1", "glb", "sniff", "version 1", write_glb_with_version, 1),
        case("glb_wrong_length", "glb", "sniff", "header says it is", write_glb_with_wrong_length),
        case("glb_without_mesh", "glb", "load", "contains no triangle mesh",
             write_glb_without_mesh),
        case("glb_points_only", "glb", "load", "contains no triangle mesh",
             write_glb_with_points_only),
        case("gltf_external_buffer", "gltf", "load", "separate file",
             write_gltf_with_external_buffer),
        case("gltf_bad_base64", "gltf", "load", "base64", write_gltf_with_bad_base64),
    ]  # fmt: skip
    return dict(entries)


def malformed_files(directory: str | Path) -> dict[str, Path]:
    """Write every malformed file into ``directory``; map case name to path.

    The file extension is the format the file claims to be. See
    :func:`malformed_cases` for the expected failure of each.
    """
    return {name: case.path for name, case in malformed_cases(directory).items()}


def textured_sphere():  # type: ignore[no-untyped-def]
    """An icosphere whose texture is red on the upper half (z > 0) and blue below."""
    import trimesh
    from PIL import Image

    sphere = trimesh.creation.icosphere(subdivisions=3)
    uv = np.c_[np.full(len(sphere.vertices), 0.5), (sphere.vertices[:, 2] + 1) / 2]
    image = np.zeros((64, 64, 3), dtype=np.uint8)
    image[:32], image[32:] = (255, 0, 0), (0, 0, 255)  # image row 0 is the top: v = 1
    sphere.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(image))
    return sphere


def write_textured_obj_zip(
    path: str | Path, *, folder: str = "scan/", with_texture: bool = True, extra_obj: bool = False
) -> Path:
    """A zip of an OBJ, its MTL and its PNG texture, as trimesh exports them."""
    import zipfile

    import trimesh

    obj_text, assets = trimesh.exchange.obj.export_obj(
        textured_sphere(), include_texture=True, return_texture=True
    )
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr(folder + "model.obj", obj_text)
        for name, data in assets.items():
            if with_texture or not name.endswith(".png"):
                archive.writestr(folder + name, data)
        if extra_obj:
            archive.writestr(folder + "other.obj", obj_text)
    return Path(path)


def write_textured_glb(path: str | Path) -> Path:
    Path(path).write_bytes(textured_sphere().export(file_type="glb"))
    return Path(path)
