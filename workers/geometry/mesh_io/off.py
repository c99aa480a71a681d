"""OFF (Object File Format) text files, including COFF vertex colours."""

from __future__ import annotations

import re

import numpy as np

from workers.geometry.mesh_io.arrays import (
    _colors_to_rgba8,
    _exclusive_cumsum,
    _finish,
    _ragged_gather,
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
    _tokens_per_line,
)

_OFF_KEYWORD = re.compile(r"^(ST)?(C)?(N)?(4)?(n)?OFF$")


def _parse_off_preamble(head: bytes, size: int) -> tuple[re.Match, int, int, int]:
    """Validate the OFF keyword and counts.

    Returns the keyword match, the vertex and face counts, and how many
    non-blank lines (after removing ``#`` comments) the header occupies.
    """
    _reject_empty(size, "off")
    _reject_foreign_magic(head, "off")
    if not _is_probably_text(head):
        raise MeshFormatError("This is not an OFF file: OFF files are text, this file is binary.")
    lines = [line.split() for line in re.sub(rb"#[^\n]*", b"", head).splitlines()]
    lines = [tokens for tokens in lines if tokens][:2]
    if not lines:
        raise MeshFormatError("This OFF file holds no data.")
    keyword_text = lines[0][0].decode("utf-8", errors="replace")
    keyword = _OFF_KEYWORD.match(keyword_text)
    if keyword is None:
        raise MeshFormatError(
            "This is not an OFF file: it should start with 'OFF' (or 'COFF', 'NOFF', ...), "
            f"but starts with {keyword_text[:30]!r}."
        )
    if keyword.group(4) or keyword.group(5):
        raise MeshFormatError(
            "This OFF file is 4-dimensional or n-dimensional; only 3D meshes are supported."
        )
    header_lines = 1 if len(lines[0]) > 1 else 2
    counts = lines[0][1:] if header_lines == 1 else (lines[1] if len(lines) > 1 else [])
    if counts[:1] == [b"BINARY"]:
        raise MeshFormatError("Binary OFF files are not supported; please export a text OFF file.")
    if not 2 <= len(counts) <= 3 or not all(t.isdigit() for t in counts):
        shown = b" ".join(counts).decode("utf-8", errors="replace")[:60]
        raise MeshFormatError(
            "The OFF header is malformed: after the keyword there must be the vertex, face "
            f"and edge counts (e.g. '8 6 12'), found {shown!r}."
        )
    vertex_count, face_count = int(counts[0]), int(counts[1])
    if vertex_count == 0:
        raise MeshFormatError("The OFF header declares 0 vertices; the file holds no mesh.")
    if face_count == 0:
        raise MeshFormatError(
            "This OFF file contains no faces, only vertices (it is a point cloud, not a "
            "surface mesh). " + POINT_CLOUD_ADVICE
        )
    needed = vertex_count * 6 + face_count * 8  # shortest lines: "0 0 0\n" and "3 0 1 2\n"
    if needed > size:
        raise MeshFormatError(
            f"The OFF file is truncated or its header is corrupt: it announces "
            f"{vertex_count:,} vertices and {face_count:,} faces, which need at least "
            f"{needed:,} bytes, but the file is only {size:,} bytes."
        )
    return keyword, vertex_count, face_count, header_lines


def _sniff_off(head: bytes, size: int) -> None:
    _parse_off_preamble(head, size)


def _load_off(data: _FileData) -> LoadedMesh:
    data = bytes(data)
    keyword, vertex_count, face_count, header_lines = _parse_off_preamble(
        data[:SNIFF_HEAD_BYTES], len(data)
    )
    buf = np.frombuffer(data, dtype=np.uint8).copy()
    starts, ends = _line_bounds(buf)
    _blank_trailing_comments(buf, starts, ord("#"))
    per_line = _tokens_per_line(buf, np.flatnonzero(buf == 10))
    data_lines = np.flatnonzero(per_line)[header_lines:]
    if data_lines.size < vertex_count + face_count:
        raise MeshFormatError(
            f"The OFF file is truncated: it announces {vertex_count:,} vertices and "
            f"{face_count:,} faces, but holds only {data_lines.size:,} data lines."
        )
    vertex_lines = data_lines[:vertex_count]
    face_lines = data_lines[vertex_count : vertex_count + face_count]

    vertex_tokens = per_line[vertex_lines]
    vertex_text = buf[starts[vertex_lines[0]] : ends[vertex_lines[-1]]].tobytes()
    values = _parse_numbers(vertex_text, np.float64, int(vertex_tokens.sum()), "OFF vertex data")
    width = int(vertex_tokens[0])
    if not (vertex_tokens == width).all() or width < 3:
        bad = int(np.argmax(vertex_tokens != width)) if width >= 3 else 0
        raise MeshFormatError(
            f"The OFF vertex on line {vertex_lines[bad] + 1:,} has {int(vertex_tokens[bad])} "
            f"values where {width if width >= 3 else 3} were expected; the file is garbled."
        )
    table = values.reshape(vertex_count, width)
    vertices = table[:, :3]
    notes: list[str] = []
    colors = None
    has_texture, has_color, has_normals = (bool(g) for g in keyword.groups()[:3])
    if has_color:
        first_color = 6 if has_normals else 3
        color_width = width - first_color - (2 if has_texture else 0)
        if color_width in (3, 4):
            channels = table[:, first_color : first_color + color_width]
            colors, color_notes = _colors_to_rgba8(
                list(channels.T), _text_color_scale(channels), "OFF vertex"
            )
            notes += color_notes
        else:
            notes.append(f"ignored COFF colours with {color_width} components (expected 3 or 4)")

    face_tokens = per_line[face_lines]
    face_text = buf[starts[face_lines[0]] : ends[face_lines[-1]]].tobytes()
    face_values = _parse_numbers(face_text, np.int64, int(face_tokens.sum()), "OFF faces")
    row_starts = _exclusive_cumsum(face_tokens)
    corner_counts = face_values[row_starts]
    if (corner_counts < 0).any() or (corner_counts + 1 > face_tokens).any():
        bad = int(np.argmax((corner_counts < 0) | (corner_counts + 1 > face_tokens)))
        raise MeshFormatError(
            f"The OFF face on line {face_lines[bad] + 1:,} announces {int(corner_counts[bad])} "
            "corners but lists fewer; the file is garbled."
        )
    corners = _ragged_gather(face_values, row_starts + 1, corner_counts)
    if (face_tokens > corner_counts + 1).any():
        notes.append("ignored per-face colours")
    comments = [
        c.decode("utf-8", errors="replace")
        for c in re.findall(rb"#([^\r\n]*)", data[:SNIFF_HEAD_BYTES])
    ]
    units, unit_notes = _units_from_comments(comments)
    return _finish(vertices, corners, corner_counts, colors, units, notes + unit_notes, "off")
