"""Wavefront OBJ files: sniffing and loading vertices, optional vertex colours and faces."""

from __future__ import annotations

import re

import numpy as np

from workers.geometry.mesh_io.arrays import (
    _colors_to_rgba8,
    _exclusive_cumsum,
    _finish,
    _text_color_scale,
)
from workers.geometry.mesh_io.common import (
    POINT_CLOUD_ADVICE,
    SNIFF_HEAD_BYTES,
    LoadedMesh,
    MeshFormatError,
    _FileData,
    _is_probably_text,
    _reject_empty,
    _reject_foreign_magic,
    _units_from_comments,
)
from workers.geometry.mesh_io.text import (
    _blank_trailing_comments,
    _line_bounds,
    _parse_numbers,
    _select_lines,
    _tokens_per_line,
)

_OBJ_KEYWORDS = frozenset(
    {
        "v", "vt", "vn", "vp", "f", "l", "p", "o", "g", "s", "mg", "mtllib", "usemtl",
        "usemap", "maplib", "lod", "shadow_obj", "trace_obj", "ctech", "stech", "cstype",
        "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv", "sp",
        "end", "con", "bevel", "c_interp", "d_interp", "call", "csh",
    }
)  # fmt: skip


def _first_meaningful_line(head: bytes, comment: bytes) -> tuple[int, bytes] | None:
    """Line number and content of the first non-blank, non-comment line in ``head``."""
    lines = head.splitlines()
    if len(head) == SNIFF_HEAD_BYTES and lines:
        lines = lines[:-1]  # the last line may be cut off by the head limit
    for number, line in enumerate(lines, start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith(comment):
            return number, stripped
    return None


def _sniff_obj(head: bytes, size: int) -> None:
    _reject_empty(size, "obj")
    _reject_foreign_magic(head, "obj")
    head = head.removeprefix(b"\xef\xbb\xbf")  # UTF-8 byte order mark
    if not _is_probably_text(head):
        raise MeshFormatError("This is not an OBJ file: OBJ files are text, this file is binary.")
    first = _first_meaningful_line(head, b"#")
    if first is None:
        if size <= len(head):
            raise MeshFormatError("This OBJ file holds only comments and blank lines, no mesh.")
        return
    number, line = first
    keyword = line.split()[0].decode("utf-8", errors="replace")
    if keyword not in _OBJ_KEYWORDS:
        raise MeshFormatError(
            f"This does not look like an OBJ file: line {number} starts with {keyword[:30]!r}, "
            "which is not an OBJ keyword (expected lines such as 'v 1.0 2.0 3.0' and "
            "'f 1 2 3')."
        )


def _load_obj(data: _FileData) -> LoadedMesh:
    data = bytes(data)
    _sniff_obj(data[:SNIFF_HEAD_BYTES], len(data))
    data = data.removeprefix(b"\xef\xbb\xbf")  # UTF-8 byte order mark
    if b"\\" in data:  # line continuation
        data = data.replace(b"\\\r\n", b" ").replace(b"\\\n", b" ")
    if b"\n" not in data and b"\r" in data:  # classic Mac line endings
        data = data.replace(b"\r", b"\n")
    if data[:1] in (b" ", b"\t") or b"\n " in data or b"\n\t" in data:
        data = re.sub(rb"(?m)^[ \t]+", b"", data)  # keywords must start their line
    buf = np.frombuffer(data, dtype=np.uint8).copy()  # writable: comments and keywords get blanked
    starts, ends = _line_bounds(buf)
    padded = np.concatenate([buf, [10, 10]])
    first, second = padded[starts], padded[starts + 1]
    second_is_space = (second == 32) | (second == 9)
    is_vertex_line = (first == ord("v")) & second_is_space
    is_face_line = (first == ord("f")) & second_is_space
    _blank_trailing_comments(buf, starts, ord("#"))
    buf[starts[is_vertex_line | is_face_line]] = 32  # drop the keyword itself
    notes: list[str] = []

    vertex_line_numbers = np.flatnonzero(is_vertex_line)
    if vertex_line_numbers.size == 0:
        raise MeshFormatError("This OBJ file contains no vertices ('v' lines).")
    vertex_text = _select_lines(buf, starts, ends, vertex_line_numbers)
    vertex_buf = np.frombuffer(vertex_text, dtype=np.uint8)
    per_line = _tokens_per_line(vertex_buf, np.flatnonzero(vertex_buf == 10))
    values = _parse_numbers(vertex_text, np.float64, int(per_line.sum()), "OBJ vertex coordinates")
    if per_line.min() < 3:
        bad = int(np.argmax(per_line < 3))
        raise MeshFormatError(
            f"Line {vertex_line_numbers[bad] + 1:,} of the OBJ file defines a vertex with "
            f"{int(per_line[bad])} coordinate(s); a vertex needs x, y and z."
        )
    colors = None
    if (per_line == per_line[0]).all():
        table = values.reshape(-1, int(per_line[0]))
        vertices = table[:, :3]
        if per_line[0] in (6, 7):  # 'v x y z r g b [a]': the common vertex-colour extension
            channels = table[:, 3:]
            colors, color_notes = _colors_to_rgba8(
                list(channels.T), _text_color_scale(channels), "OBJ vertex"
            )
            notes += color_notes
    else:
        row_starts = _exclusive_cumsum(per_line)
        vertices = values[row_starts[:, None] + np.arange(3)]

    face_line_numbers = np.flatnonzero(is_face_line)
    if face_line_numbers.size == 0:
        raise MeshFormatError(
            "This OBJ file contains no faces, only vertices (it is a point cloud, not a "
            "surface mesh). " + POINT_CLOUD_ADVICE
        )
    face_text = _select_lines(buf, starts, ends, face_line_numbers)
    face_text = re.sub(rb"/[^ \t\r\n]*", b"", face_text)  # keep the vertex part of v/vt/vn
    face_buf = np.frombuffer(face_text, dtype=np.uint8)
    corner_counts = _tokens_per_line(face_buf, np.flatnonzero(face_buf == 10))
    corners = _parse_numbers(face_text, np.int64, int(corner_counts.sum()), "OBJ face indices")
    corners = _resolve_obj_indices(
        corners, corner_counts, face_line_numbers, is_vertex_line, len(vertices)
    )
    skipped = {
        "texture coordinates (vt)": ((first == ord("v")) & (second == ord("t"))).sum(),
        "normals (vn)": ((first == ord("v")) & (second == ord("n"))).sum(),
    }
    ignored = [f"{int(n):,} {what}" for what, n in skipped.items() if n]
    if ignored:
        notes.append("ignored " + " and ".join(ignored))
    if b"mtllib" in data or b"usemtl" in data:
        notes.append("ignored materials (mtllib/usemtl)")
    comments = [
        c.decode("utf-8", errors="replace")
        for c in re.findall(rb"(?m)^#([^\r\n]*)", data[:SNIFF_HEAD_BYTES])
    ]
    units, unit_notes = _units_from_comments(comments)
    return _finish(
        vertices,
        corners,
        corner_counts,
        colors,
        units,
        notes + unit_notes,
        "obj",
        indices_checked=True,
    )


def _resolve_obj_indices(
    corners: np.ndarray,
    corner_counts: np.ndarray,
    face_line_numbers: np.ndarray,
    is_vertex_line: np.ndarray,
    vertex_count: int,
) -> np.ndarray:
    """Convert OBJ 1-based / negative (relative) corner numbers to 0-based indices."""
    if corner_counts.min() < 3:
        bad = int(np.argmax(corner_counts < 3))
        raise MeshFormatError(
            f"Line {face_line_numbers[bad] + 1:,} of the OBJ file defines a face with "
            f"{int(corner_counts[bad])} corner(s); every face needs at least 3."
        )
    line_of_corner = np.repeat(face_line_numbers, corner_counts)
    if (corners == 0).any():
        line = int(line_of_corner[np.argmax(corners == 0)]) + 1
        raise MeshFormatError(
            f"Line {line:,} of the OBJ file refers to vertex 0, but OBJ vertex numbers start "
            "at 1. The file is garbled."
        )
    resolved = corners - 1
    negative = corners < 0
    if negative.any():
        vertices_before = np.cumsum(is_vertex_line)  # 'v' lines up to and including each line
        # -1 means the most recent vertex defined before this face line
        resolved[negative] = vertices_before[line_of_corner[negative]] + corners[negative]
    out_of_range = (resolved < 0) | (resolved >= vertex_count)
    if out_of_range.any():
        first_bad = int(np.argmax(out_of_range))
        line = int(line_of_corner[first_bad]) + 1
        written = int(corners[first_bad])
        if written < 0:
            raise MeshFormatError(
                f"Line {line:,} of the OBJ file refers to vertex {written} (counting back from "
                "the face), which goes before the first vertex. The face list is corrupt."
            )
        raise MeshFormatError(
            f"Line {line:,} of the OBJ file refers to vertex {written:,}, but the file defines "
            f"only {vertex_count:,} vertices (OBJ numbers them from 1). The face list is "
            "corrupt or belongs to another mesh."
        )
    return resolved
