"""PLY headers: property types, the parsed header, its validation, and the check that the
file is large enough for the data the header announces."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np

from workers.geometry.mesh_io.common import (
    POINT_CLOUD_ADVICE,
    MeshFormatError,
    _reject_empty,
    _reject_foreign_magic,
)

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip
#: Byte order of binary PLY data, in numpy's and struct's notation.
_ByteOrder: TypeAlias = Literal["<", ">"]
_PLY_ENCODINGS: dict[str, _ByteOrder | None] = {
    "ascii": None,
    "binary_little_endian": "<",
    "binary_big_endian": ">",
}
_PLY_FACE_INDEX_NAMES = ("vertex_indices", "vertex_index")
_PLY_COLOR_NAMES = (
    ("red", "green", "blue", "alpha"),
    ("diffuse_red", "diffuse_green", "diffuse_blue", "diffuse_alpha"),
    ("r", "g", "b", "a"),
)


@dataclass(frozen=True)
class _PlyProperty:
    name: str
    value_type: np.dtype  # scalar type, or list item type
    count_type: np.dtype | None = None  # set for list properties

    @property
    def is_list(self) -> bool:
        return self.count_type is not None


@dataclass(frozen=True)
class _PlyElement:
    name: str
    count: int
    properties: tuple[_PlyProperty, ...]

    def property_named(self, *names: str) -> _PlyProperty | None:
        for prop in self.properties:
            if prop.name in names:
                return prop
        return None


@dataclass(frozen=True)
class _PlyHeader:
    byte_order: _ByteOrder | None  # "<" or ">" for binary, None for ascii
    elements: tuple[_PlyElement, ...]
    comments: tuple[str, ...]
    data_offset: int

    def element(self, name: str) -> _PlyElement | None:
        for element in self.elements:
            if element.name == name:
                return element
        return None


def _ply_header_error(detail: str) -> MeshFormatError:
    return MeshFormatError(f"The PLY header is malformed: {detail}.")


def _parse_ply_header(head: bytes, file_size: int) -> _PlyHeader:
    """Parse and validate a PLY header found in ``head`` (the file's first bytes)."""
    _reject_empty(file_size, "ply")
    _reject_foreign_magic(head, "ply")
    first_line = head.split(b"\n", 1)[0].rstrip(b"\r").strip()
    if first_line != b"ply":
        raise MeshFormatError(
            "This is not a PLY file: a PLY file starts with the line 'ply', this one starts "
            f"with {head[:16]!r}."
        )
    end = _find_ply_header_end(head, file_size)
    lines = head[:end].decode("ascii", errors="replace").splitlines()
    byte_order: _ByteOrder | None = None
    saw_format = False
    elements: list[tuple[str, int, list[_PlyProperty]]] = []
    comments: list[str] = []
    for number, raw_line in enumerate(lines[1:], start=2):
        line = raw_line.strip()
        tokens = line.split()
        if not tokens or tokens[0] == "end_header":
            continue
        keyword = tokens[0]
        where = f"line {number} ({line[:60]!r})"
        if keyword in ("comment", "obj_info"):
            comments.append(line[len(keyword) :].strip())
        elif keyword == "format":
            if len(tokens) != 3 or tokens[1] not in _PLY_ENCODINGS:
                raise _ply_header_error(
                    f"{where} should read 'format ascii 1.0', 'format binary_little_endian 1.0' "
                    "or 'format binary_big_endian 1.0'"
                )
            if not tokens[2].startswith("1"):
                raise _ply_header_error(f"{where}: only PLY version 1.0 is supported")
            byte_order = _PLY_ENCODINGS[tokens[1]]
            saw_format = True
        elif keyword == "element":
            if len(tokens) != 3:
                raise _ply_header_error(f"{where} should read 'element <name> <count>'")
            if not tokens[2].isdigit():
                raise _ply_header_error(f"{where}: the element count is not a whole number")
            elements.append((tokens[1], int(tokens[2]), []))
        elif keyword == "property":
            if not elements:
                raise _ply_header_error(f"{where} declares a property before any element")
            elements[-1][2].append(_parse_ply_property(tokens, where))
        else:
            raise _ply_header_error(f"{where} is not a PLY header line")
    if not saw_format:
        raise _ply_header_error("there is no 'format' line")
    header = _PlyHeader(
        byte_order=byte_order,
        elements=tuple(_PlyElement(name, count, tuple(props)) for name, count, props in elements),
        comments=tuple(comments),
        data_offset=end,
    )
    _validate_ply_elements(header)
    _check_ply_size(header, file_size)
    return header


def _find_ply_header_end(head: bytes, file_size: int) -> int:
    """Offset of the first data byte: just after the 'end_header' line terminator."""
    match = re.search(rb"(?:\A|\n|\r)end_header[ \t]*(?:\r\n|\n|\r|\Z)", head)
    # ending exactly at the edge of the head, the line terminator may lie beyond it
    cut_at_edge = match is not None and match.end() == len(head) < file_size
    if match and not cut_at_edge:
        return match.end()
    if file_size > len(head):
        raise _ply_header_error(
            f"no 'end_header' line within the first {len(head) // 1024} KiB of the file"
        )
    raise _ply_header_error("the header never ends (there is no 'end_header' line)")


def _parse_ply_property(tokens: list[str], where: str) -> _PlyProperty:
    accepted = ", ".join(sorted(_PLY_TYPES))
    if len(tokens) >= 2 and tokens[1] == "list":
        if len(tokens) != 5:
            raise _ply_header_error(
                f"{where} should read 'property list <count type> <index type> <name>'"
            )
        count_type, item_type = tokens[2], tokens[3]
        for type_name in (count_type, item_type):
            if type_name not in _PLY_TYPES:
                raise _ply_header_error(
                    f"{where}: unknown type {type_name!r} (accepted types: {accepted})"
                )
        if np.dtype(_PLY_TYPES[count_type]).kind not in "iu":
            raise _ply_header_error(f"{where}: a list's count type must be an integer type")
        return _PlyProperty(
            tokens[4], np.dtype(_PLY_TYPES[item_type]), np.dtype(_PLY_TYPES[count_type])
        )
    if len(tokens) != 3:
        raise _ply_header_error(f"{where} should read 'property <type> <name>'")
    if tokens[1] not in _PLY_TYPES:
        raise _ply_header_error(f"{where}: unknown type {tokens[1]!r} (accepted types: {accepted})")
    return _PlyProperty(tokens[2], np.dtype(_PLY_TYPES[tokens[1]]))


def _validate_ply_elements(header: _PlyHeader) -> None:
    vertex = header.element("vertex")
    if vertex is None:
        raise MeshFormatError(
            "The PLY header declares no 'vertex' element, so the file holds no vertices."
        )
    for axis in "xyz":
        prop = vertex.property_named(axis)
        if prop is None or prop.is_list:
            raise MeshFormatError(
                f"The PLY 'vertex' element has no '{axis}' coordinate property; found "
                f"{', '.join(p.name for p in vertex.properties) or 'no properties'}."
            )
    if vertex.count == 0:
        raise MeshFormatError("The PLY header declares 0 vertices; the file holds no mesh.")
    face = header.element("face")
    if face is None or face.count == 0:
        raise MeshFormatError(
            "This PLY file contains no faces, only vertices (it is a point cloud, not a "
            "surface mesh). " + POINT_CLOUD_ADVICE
        )
    indices = face.property_named(*_PLY_FACE_INDEX_NAMES)
    if indices is None or not indices.is_list:
        raise MeshFormatError(
            "The PLY 'face' element has no 'vertex_indices' list property; found "
            f"{', '.join(p.name for p in face.properties) or 'no properties'}."
        )
    if indices.value_type.kind not in "iu":
        raise MeshFormatError("The PLY face vertex indices must be integers, not floating point.")


def _ply_min_record_size(element: _PlyElement, binary: bool) -> int:
    """Smallest possible size of one record: bytes (binary) or characters (ascii)."""
    size = 0
    for prop in element.properties:
        # a face needs at least 3 corners; other lists may be empty
        min_items = 3 if element.name == "face" and prop.name in _PLY_FACE_INDEX_NAMES else 0
        if binary:
            size += prop.value_type.itemsize * (min_items if prop.is_list else 1)
            size += prop.count_type.itemsize if prop.count_type is not None else 0
        else:
            size += 2 * ((1 + min_items) if prop.is_list else 1)  # digit + separator
    return size


def _describe_counts(header: _PlyHeader) -> str:
    parts = []
    for element in header.elements:
        noun = {"vertex": "vertices", "face": "faces"}.get(
            element.name, f"'{element.name}' records"
        )
        parts.append(f"{element.count:,} {noun}")
    return " and ".join(parts) if len(parts) <= 2 else ", ".join(parts)


def _check_ply_size(header: _PlyHeader, file_size: int) -> None:
    binary = header.byte_order is not None
    available = file_size - header.data_offset
    for element in header.elements:
        # an element larger than the whole file: corrupt count, not a cut-short upload
        if element.count * max(1, _ply_min_record_size(element, binary)) > 10 * file_size:
            raise MeshFormatError(
                f"The PLY header is corrupt: it announces {element.count:,} "
                f"{'vertices' if element.name == 'vertex' else element.name + ' records'}, "
                f"but the whole file is only {file_size:,} bytes, far too small to hold that "
                "many."
            )
    needed = sum(e.count * _ply_min_record_size(e, binary) for e in header.elements)
    if not binary:
        needed -= 1  # the last number needs no separator
    if needed > available:
        unit = "bytes" if binary else "characters"
        raise MeshFormatError(
            f"The PLY file is truncated: its header announces {_describe_counts(header)}, "
            f"which need at least {needed:,} {unit} of data (every face having at least 3 "
            f"corners), but the file holds only "
            f"{available:,} bytes after the header ({needed - available:,} missing). The "
            "upload or export may have been cut short."
        )
