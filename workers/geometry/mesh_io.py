"""Read uploaded 3D scan files into plain numpy arrays, faithfully and fast.

Two entry points serve the ingest pipeline:

* :func:`sniff` runs synchronously while a file is uploaded. It reads only the
  first :data:`SNIFF_HEAD_BYTES` bytes and the file size, so it takes
  milliseconds even for multi-gigabyte files, and rejects files that are
  clearly not what their name claims (wrong magic, malformed headers,
  truncated binary payloads).
* :func:`load_mesh` reads the whole file into a :class:`LoadedMesh`. Vertices
  are returned exactly as stored, in file order; nothing is merged, dropped or
  reordered. Every transformation that *is* applied (triangulating polygons,
  flattening glTF node transforms, ...) is recorded in ``LoadedMesh.notes``.

Every problem with a file is reported as a :class:`MeshFormatError` whose
message is written for museum staff: it says what is wrong with the file, not
which line of the parser failed.

PLY, OBJ, OFF and STL are parsed here with numpy (structured dtypes for binary
data, ``np.fromstring`` for text), which is both faster and more faithful than
general-purpose loaders. glTF/GLB parsing is delegated to trimesh
(``process=False``); node transforms are applied here.

This module is pure: it depends on numpy and trimesh only.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import mmap
import os
import re
import struct
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, NamedTuple, TypeAlias, cast

import numpy as np

if TYPE_CHECKING:
    import trimesh

__all__ = [
    "SNIFF_HEAD_BYTES",
    "SUPPORTED_FORMATS",
    "LoadedMesh",
    "MeshFormatError",
    "UnsupportedFormatError",
    "format_from_filename",
    "load_mesh",
    "sniff",
]

SUPPORTED_FORMATS: tuple[str, ...] = ("ply", "obj", "stl", "off", "glb", "gltf")

#: How much of a file :func:`sniff` reads. Headers (PLY, OFF, GLB) must end within it.
SNIFF_HEAD_BYTES = 64 * 1024

_DISPLAY_NAMES = {
    "ply": "PLY",
    "obj": "OBJ",
    "stl": "STL",
    "off": "OFF",
    "glb": "GLB",
    "gltf": "glTF",
}
_FORMAT_NAMES = {
    "ply": "a PLY",
    "obj": "an OBJ",
    "stl": "an STL",
    "off": "an OFF",
    "glb": "a GLB",
    "gltf": "a glTF",
}


class MeshFormatError(ValueError):
    """The file is not a readable mesh of the claimed format.

    The message is shown to museum staff as is, so it describes the problem
    with the file in plain words.
    """


class UnsupportedFormatError(MeshFormatError):
    """The file name does not end in one of :data:`SUPPORTED_FORMATS`."""


class LoadedMesh(NamedTuple):
    """A triangle mesh read from a file, with a record of how it was read.

    Attributes
    ----------
    vertices : numpy.ndarray
        Shape ``(n, 3)``, dtype ``float64``. Exactly the file's vertices in file
        order, including vertices no face refers to.
    faces : numpy.ndarray
        Shape ``(m, 3)``, dtype ``int64``, 0-based indices into ``vertices``.
        Polygons with more than three corners are fan-triangulated in place,
        so triangles keep the order of the polygons they came from.
    vertex_colors : numpy.ndarray or None
        Shape ``(n, 4)``, dtype ``uint8`` (RGBA), or ``None`` when the file
        stores no per-vertex colours.
    units : str or None
        Length unit the file declares (``"mm"``, ``"cm"``, ``"m"``, ``"um"``,
        ``"km"``, ``"in"``, ``"ft"``), ``"m"`` for glTF/GLB by specification,
        ``None`` when unknown.
    notes : tuple of str
        Human-readable description of every transformation applied and of
        any data that was ignored.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_colors: np.ndarray | None
    units: str | None
    notes: tuple[str, ...]


# --------------------------------------------------------------------------- public API


def format_from_filename(filename: str) -> str:
    """Return the mesh format implied by a file name's extension.

    Parameters
    ----------
    filename : str
        A file name or path, e.g. ``"Capital_03.PLY"``.

    Returns
    -------
    str
        The lower-cased extension, one of :data:`SUPPORTED_FORMATS`.

    Raises
    ------
    UnsupportedFormatError
        If the extension is missing or not supported; the message lists the
        accepted extensions.
    """
    if not isinstance(filename, str | os.PathLike):
        raise TypeError(f"filename must be a string, not {type(filename).__name__}")
    name = os.path.basename(os.fspath(filename)).strip()
    accepted = ", ".join(f".{fmt}" for fmt in SUPPORTED_FORMATS)
    stem, dot, extension = name.rpartition(".")
    if not dot or not stem:
        raise UnsupportedFormatError(
            f"The file name {name!r} has no extension, so its format is unknown. "
            f"Accepted mesh formats are: {accepted}."
        )
    fmt = extension.lower()
    if fmt not in SUPPORTED_FORMATS:
        raise UnsupportedFormatError(
            f"Files ending in .{extension} are not accepted. Accepted mesh formats are: {accepted}."
        )
    return fmt


def sniff(path: str | os.PathLike, fmt: str) -> None:
    """Quickly check that a file plausibly is a mesh of the given format.

    Reads at most :data:`SNIFF_HEAD_BYTES` bytes plus the file size, so it is
    fast enough to run while the upload request is still open. Passing
    ``sniff`` does not guarantee :func:`load_mesh` succeeds (text formats are
    only checked at their start), but a failure is definite.

    Parameters
    ----------
    path : str or os.PathLike
        The uploaded file.
    fmt : str
        One of :data:`SUPPORTED_FORMATS`, e.g. from :func:`format_from_filename`.

    Raises
    ------
    MeshFormatError
        If the file is empty, looks like another kind of file, has a malformed
        header, declares more data than the file holds, or (PLY, OFF) declares
        no faces at all.
    UnsupportedFormatError
        If ``fmt`` is not supported.
    OSError
        If the file cannot be opened.
    """
    fmt = _checked_format(fmt)
    size = os.stat(path).st_size
    with open(path, "rb") as stream:
        head = stream.read(SNIFF_HEAD_BYTES)
    _SNIFFERS[fmt](head, size)


def load_mesh(path: str | os.PathLike, fmt: str) -> LoadedMesh:
    """Read a mesh file completely.

    Parameters
    ----------
    path : str or os.PathLike
        The mesh file.
    fmt : str
        One of :data:`SUPPORTED_FORMATS`.

    Returns
    -------
    LoadedMesh
        Vertices ``(n, 3) float64``, triangles ``(m, 3) int64``, optional RGBA
        colours ``(n, 4) uint8``, declared units and notes.

    Raises
    ------
    MeshFormatError
        For every problem with the file's content: anything :func:`sniff`
        rejects, NaN or infinite coordinates, face indices outside the vertex
        list, files without faces, glTF without a triangle mesh or with
        external buffers, and truncated or garbled data.
    UnsupportedFormatError
        If ``fmt`` is not supported.
    OSError
        If the file cannot be read.

    Notes
    -----
    The file is memory-mapped while it is read, so it must not be truncated
    by another process meanwhile. The returned arrays never refer to the file.
    """
    fmt = _checked_format(fmt)
    with open(path, "rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        # binary payloads are viewed in place instead of copied into a fresh buffer
        data = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    try:
        return _LOADERS[fmt](data)
    except (MeshFormatError, MemoryError):
        raise
    except Exception as exc:  # any parser failure means the file is garbled
        raise MeshFormatError(
            f"This file could not be read as {_FORMAT_NAMES[fmt]} file; its content is "
            f"damaged or garbled (technical detail: {type(exc).__name__}: {exc})."
        ) from exc
    finally:
        if isinstance(data, mmap.mmap):
            with contextlib.suppress(BufferError):  # views kept alive by a traceback
                data.close()  # otherwise closed when the last view is collected


# --------------------------------------------------------------------------- shared helpers

#: What a loader reads: the memory-mapped file, or ``b""`` for an empty file.
_FileData: TypeAlias = bytes | mmap.mmap


def _checked_format(fmt: str) -> str:
    if not isinstance(fmt, str) or fmt.lower() not in SUPPORTED_FORMATS:
        accepted = ", ".join(SUPPORTED_FORMATS)
        raise UnsupportedFormatError(
            f"Unsupported mesh format {fmt!r}. Accepted formats are: {accepted}."
        )
    return fmt.lower()


# Magic numbers of files people upload by mistake. Checked before format-specific parsing.
_FOREIGN_MAGICS: tuple[tuple[bytes, str], ...] = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"\xff\xd8\xff", "a JPEG image"),
    (b"GIF87a", "a GIF image"),
    (b"GIF89a", "a GIF image"),
    (b"II*\x00", "a TIFF image"),
    (b"MM\x00*", "a TIFF image"),
    (b"%PDF", "a PDF document"),
    (b"PK\x03\x04", "a ZIP archive"),
    (b"PK\x05\x06", "a ZIP archive"),
    (b"\x1f\x8b", "a gzip-compressed file"),
    (b"7z\xbc\xaf\x27\x1c", "a 7-Zip archive"),
    (b"Rar!\x1a\x07", "a RAR archive"),
    (b"glTF", "a GLB (binary glTF) file"),
    (b"ply\n", "a PLY file"),
    (b"ply\r\n", "a PLY file"),
)
_MAGIC_OWNER = {"a GLB (binary glTF) file": "glb", "a PLY file": "ply"}


def _reject_foreign_magic(head: bytes, fmt: str) -> None:
    for magic, description in _FOREIGN_MAGICS:
        if head.startswith(magic) and _MAGIC_OWNER.get(description) != fmt:
            hint = ""
            if "archive" in description or "compressed" in description:
                hint = " Please extract the mesh file and upload it directly."
            raise MeshFormatError(
                f"This looks like {description}, not {_FORMAT_NAMES[fmt]} file.{hint}"
            )


def _reject_empty(size: int, fmt: str) -> None:
    if size == 0:
        raise MeshFormatError(f"The file is empty (0 bytes); it is not {_FORMAT_NAMES[fmt]} file.")


def _plural(count: int, noun: str, plural: str | None = None) -> str:
    """``"1 face"``, ``"2,500 faces"``; pass ``plural`` for irregular nouns."""
    return f"{count:,} {noun}" if count == 1 else f"{count:,} {plural or noun + 's'}"


def _is_probably_text(head: bytes) -> bool:
    """True when the first kilobyte holds no NUL bytes (binary files almost always do)."""
    return b"\x00" not in head[:1024]


_UNIT_WORDS = {
    "mm": "mm", "millimeter": "mm", "millimeters": "mm", "millimetre": "mm", "millimetres": "mm",
    "cm": "cm", "centimeter": "cm", "centimeters": "cm", "centimetre": "cm", "centimetres": "cm",
    "m": "m", "meter": "m", "meters": "m", "metre": "m", "metres": "m",
    "um": "um", "µm": "um", "micron": "um", "microns": "um", "micrometer": "um",
    "micrometers": "um", "micrometre": "um", "micrometres": "um",
    "km": "km", "kilometer": "km", "kilometers": "km", "kilometre": "km", "kilometres": "km",
    "in": "in", "inch": "in", "inches": "in",
    "ft": "ft", "foot": "ft", "feet": "ft",
}  # fmt: skip
# "units mm", "Units: millimetres", "units are meters", "unit = cm" (but not "unit normal")
_UNITS_PATTERN = re.compile(
    r"\b(?:units\b\s*(?:[:=]|\bare\b|\bis\b)?|unit\s*[:=])\s*(?:\bin\s+)?([a-zµ]+)\b",
    re.IGNORECASE,
)


def _units_from_comments(comments: Sequence[str]) -> tuple[str | None, list[str]]:
    """Find a declaration like ``units mm`` or ``Units: millimetres`` in comment text."""
    for comment in comments:
        match = _UNITS_PATTERN.search(comment)
        if match:
            word = match.group(1).lower()
            if word in _UNIT_WORDS:
                return _UNIT_WORDS[word], []
            return None, [
                f"a comment mentions units {word!r}, which is not a known length "
                "unit; units left unknown"
            ]
    return None, []


def _exclusive_cumsum(counts: np.ndarray) -> np.ndarray:
    starts = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    return starts


def _ragged_gather(flat: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Concatenate ``flat[s:s+c]`` for every (s, c) pair, vectorised."""
    total = int(counts.sum())
    positions = np.arange(total, dtype=np.int64)
    positions -= np.repeat(_exclusive_cumsum(counts) - starts, counts)
    return flat[positions]


def _check_finite(vertices: np.ndarray) -> None:
    finite_rows = np.isfinite(vertices).all(axis=1)
    if not finite_rows.all():
        bad = np.flatnonzero(~finite_rows)
        verb = "has" if bad.size == 1 else "have"
        raise MeshFormatError(
            f"{_plural(bad.size, 'vertex', 'vertices')} {verb} NaN or infinite coordinates "
            f"(the first is vertex {bad[0]:,}, counting from 0: {vertices[bad[0]].tolist()}). "
            "The scan must be exported with valid coordinates."
        )


def _check_polygon_indices(flat: np.ndarray, counts: np.ndarray, vertex_count: int) -> None:
    """Validate 0-based polygon corner indices; faces are reported counting from 0."""
    if counts.size and counts.min() < 3:
        face = int(np.argmax(counts < 3))
        raise MeshFormatError(
            f"Face {face:,} (counting from 0) has only {_plural(int(counts[face]), 'corner')}; "
            "every face needs at least 3."
        )
    if flat.size == 0:
        return
    low, high = int(flat.min()), int(flat.max())
    if low >= 0 and high < vertex_count:
        return
    bad_corner = int(np.argmax(flat < 0)) if low < 0 else int(np.argmax(flat >= vertex_count))
    face = int(np.searchsorted(np.cumsum(counts), bad_corner, side="right"))
    index = int(flat[bad_corner])
    if index < 0:
        raise MeshFormatError(
            f"Face {face:,} (counting from 0) refers to vertex index {index:,}; vertex "
            "indices cannot be negative. The face list is corrupt."
        )
    raise MeshFormatError(
        f"Face {face:,} (counting from 0) refers to vertex index {index:,}, but the file has "
        f"only {_plural(vertex_count, 'vertex', 'vertices')} (valid indices are 0 to "
        f"{vertex_count - 1:,}). The face list is corrupt or belongs to another mesh."
    )


_POLYGON_NAMES = {4: "quad", 5: "pentagon", 6: "hexagon"}


def _fan_triangulate(flat: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Turn polygons (corner lists ``flat`` split by ``counts``) into ``(m, 3) int64`` triangles.

    Each polygon ``(v0, v1, ..., vk)`` becomes ``(v0, vi, vi+1)`` for ``i = 1..k-1``;
    triangles stay in the order of their polygons.
    """
    flat = flat.astype(np.int64, copy=False)
    if counts.size == 0:
        return np.empty((0, 3), dtype=np.int64), []
    first = int(counts[0])
    triangles: np.ndarray
    if (counts == first).all():
        polygons = flat.reshape(-1, first)
        if first == 3:
            return polygons, []
        triangles = np.empty((polygons.shape[0], first - 2, 3), dtype=np.int64)
        triangles[:, :, 0] = polygons[:, :1]
        triangles[:, :, 1] = polygons[:, 1:-1]
        triangles[:, :, 2] = polygons[:, 2:]
        triangles = triangles.reshape(-1, 3)
    else:
        starts = _exclusive_cumsum(counts)
        per_polygon = counts - 2
        polygon_of_triangle = np.repeat(np.arange(counts.size), per_polygon)
        fan_step = np.arange(polygon_of_triangle.size, dtype=np.int64)
        fan_step -= np.repeat(_exclusive_cumsum(per_polygon), per_polygon)
        base = starts[polygon_of_triangle]
        triangles = np.stack(
            [flat[base], flat[base + 1 + fan_step], flat[base + 2 + fan_step]], axis=1
        )
    notes = []
    for size in np.unique(counts[counts > 3]).tolist():
        polygon_count = int((counts == size).sum())
        name = _POLYGON_NAMES.get(size, f"{size}-sided polygon")
        notes.append(
            f"triangulated {_plural(polygon_count, name)} into "
            f"{_plural(polygon_count * (size - 2), 'triangle')} (fan from each polygon's "
            "first corner)"
        )
    return triangles, notes


def _finish(
    vertices: np.ndarray,
    flat: np.ndarray,
    counts: np.ndarray,
    colors: np.ndarray | None,
    units: str | None,
    notes: list[str],
    fmt: str,
    indices_checked: bool = False,
) -> LoadedMesh:
    """Validate polygons and coordinates, triangulate and package the result."""
    if counts.size == 0:
        raise MeshFormatError(
            f"This {_DISPLAY_NAMES[fmt]} file contains no faces, only "
            f"{'vertices' if len(vertices) else 'a header'} (it is a point cloud, not a "
            "surface mesh). Please upload a meshed surface."
        )
    vertices = np.ascontiguousarray(vertices, dtype=np.float64)
    if not indices_checked:
        _check_polygon_indices(flat, counts, len(vertices))
    _check_finite(vertices)
    faces, triangulation_notes = _fan_triangulate(flat, counts)
    return LoadedMesh(
        vertices=vertices,
        faces=np.ascontiguousarray(faces),
        vertex_colors=colors,
        units=units,
        notes=tuple(triangulation_notes + notes),
    )


def _colors_to_rgba8(
    channels: Sequence[np.ndarray], scale: str, source: str
) -> tuple[np.ndarray, list[str]]:
    """Convert 3 (RGB) or 4 (RGBA) colour channels of length n to ``(n, 4) uint8``.

    ``scale`` says how the file encodes a channel: ``"unit"`` (floats 0..1),
    ``"8bit"`` (0..255) or ``"16bit"`` (0..65535). Out-of-range values are clipped.
    """
    count = len(channels[0])
    rgba = np.full((count, 4), 255, dtype=np.uint8)
    for column, channel in enumerate(channels):
        values = np.asarray(channel)
        if scale == "unit":
            rgba[:, column] = np.rint(np.clip(values.astype(np.float64), 0.0, 1.0) * 255.0)
        elif scale == "16bit":
            rgba[:, column] = np.rint(np.clip(values, 0, 65535) / 257.0)
        elif values.dtype == np.uint8:
            rgba[:, column] = values
        else:
            rgba[:, column] = np.clip(values, 0, 255)
    notes = []
    if scale == "unit":
        notes.append(f"converted {source} colours from 0-1 floating point to 8-bit")
    elif scale == "16bit":
        notes.append(f"converted {source} colours from 16-bit to 8-bit")
    if len(channels) == 3:
        notes.append(f"{source} colours have no alpha; set alpha to 255 (opaque)")
    return rgba, notes


def _text_color_scale(channels: np.ndarray) -> str:
    """Colours written as text: fractions mean 0..1, whole numbers above 1 mean 0..255."""
    if channels.size and (np.mod(channels, 1) == 0).all() and channels.max() > 1:
        return "8bit"
    return "unit"


# Whitespace lookup for byte buffers: space, tab, CR, LF, VT, FF.
_WHITESPACE = np.zeros(256, dtype=bool)
_WHITESPACE[[9, 10, 11, 12, 13, 32]] = True


def _count_tokens(text: bytes | np.ndarray) -> int:
    buf = np.frombuffer(text, dtype=np.uint8) if isinstance(text, bytes) else text
    if buf.size == 0:
        return 0
    is_space = _WHITESPACE[buf]
    starts = int(np.count_nonzero(is_space[:-1] & ~is_space[1:]))
    return starts + (0 if is_space[0] else 1)


def _tokens_per_line(buf: np.ndarray, newline_positions: np.ndarray) -> np.ndarray:
    """Number of whitespace-separated tokens on each line of a byte buffer.

    ``newline_positions`` are the indices of ``\\n`` bytes; the buffer may or
    may not end with one. Returns one count per line.
    """
    if buf.size == 0:
        return np.zeros(0, dtype=np.int64)
    is_space = _WHITESPACE[buf]
    token_start = ~is_space
    token_start[1:] &= is_space[:-1]
    line_count = newline_positions.size + (0 if buf[-1] == 10 else 1)
    line_of_token = np.searchsorted(newline_positions, np.flatnonzero(token_start))
    return np.bincount(line_of_token, minlength=line_count).astype(np.int64)


def _parse_numbers(text: bytes, dtype: type, expected: int, what: str) -> np.ndarray:
    """Parse whitespace-separated numbers with numpy's C parser, failing loudly."""
    values: np.ndarray | None
    try:
        with warnings.catch_warnings():
            # numpy only warns (DeprecationWarning) when it stops at an unparsable token
            warnings.simplefilter("error", DeprecationWarning)
            values = np.fromstring(text, dtype=dtype, sep=" ")
    except (ValueError, DeprecationWarning):
        values = None
    if values is None or values.size != expected:
        bad = _first_bad_token(text, dtype)
        detail = f": {bad!r} is not a valid number" if bad is not None else ""
        raise MeshFormatError(f"The {what} could not be read{detail}. The file is garbled.")
    return values


def _first_bad_token(text: bytes, dtype: type) -> str | None:
    # Error path only: find the offending token for the message.
    convert = int if np.issubdtype(dtype, np.integer) else float
    for token in text.split():
        try:
            convert(token)
        except ValueError:
            return token.decode("utf-8", errors="replace")[:40]
    return None


# --------------------------------------------------------------------------- PLY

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
            "surface mesh). Please upload a meshed surface."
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


def _ply_color_scale(types: Sequence[np.dtype]) -> str:
    if any(t.kind == "f" for t in types):
        return "unit"
    if any(t.itemsize == 2 for t in types):
        return "16bit"
    return "8bit"


def _sniff_ply(head: bytes, size: int) -> None:
    _parse_ply_header(head, size)


def _load_ply(data: _FileData) -> LoadedMesh:
    header = _parse_ply_header(data[:SNIFF_HEAD_BYTES], len(data))
    if header.byte_order is None:
        columns = _read_ply_ascii(data, header)
    else:
        columns = _read_ply_binary(data, header)
    vertex = header.element("vertex")
    face = header.element("face")
    # _parse_ply_header has checked that both elements exist and have the needed properties
    assert vertex is not None and face is not None
    vertex_columns, face_columns = columns["vertex"], columns["face"]
    vertices = np.empty((vertex.count, 3), dtype=np.float64)
    for axis, name in enumerate("xyz"):
        vertices[:, axis] = vertex_columns[name]
    notes: list[str] = []
    colors = None
    used = {"x", "y", "z"}
    for names in _PLY_COLOR_NAMES:
        rgb = [vertex.property_named(name) for name in names[:3]]
        present = [p for p in rgb if p is not None and not p.is_list]
        if len(present) < 3:
            continue
        alpha = vertex.property_named(names[3])
        if alpha is not None and not alpha.is_list:
            present.append(alpha)
        scale = _ply_color_scale([p.value_type for p in present])
        colors, color_notes = _colors_to_rgba8(
            [vertex_columns[p.name] for p in present], scale, "vertex"
        )
        notes += color_notes
        used.update(p.name for p in present)
        break
    ignored = [p.name for p in vertex.properties if p.name not in used]
    if ignored:
        notes.append(f"ignored vertex properties: {', '.join(ignored)}")
    index_prop = face.property_named(*_PLY_FACE_INDEX_NAMES)
    assert index_prop is not None  # checked by _validate_ply_elements
    counts, flat = face_columns[index_prop.name]
    ignored_face = [p.name for p in face.properties if p is not index_prop]
    if ignored_face:
        notes.append(f"ignored face properties: {', '.join(ignored_face)}")
    other = [e for e in header.elements if e.name not in ("vertex", "face")]
    if other:
        notes.append("ignored elements: " + ", ".join(f"{e.name} ({e.count:,})" for e in other))
    units, unit_notes = _units_from_comments(header.comments)
    return _finish(vertices, flat, counts, colors, units, notes + unit_notes, "ply")


def _ply_truncated(element: _PlyElement) -> MeshFormatError:
    return MeshFormatError(
        f"The PLY file is truncated: the data ends inside the '{element.name}' element "
        f"({element.count:,} records announced). The upload or export may have been cut short."
    )


def _read_ply_binary(data: _FileData, header: _PlyHeader) -> dict[str, dict]:
    """Read the vertex and face elements of a binary PLY.

    Returns ``{element name: {property name: array or (counts, flat items)}}``.
    """
    order = header.byte_order
    assert order is not None  # only called for binary PLY
    offset = header.data_offset
    result: dict[str, dict] = {}
    for element in header.elements:
        if "vertex" in result and "face" in result:
            break  # later elements are not needed
        if not any(p.is_list for p in element.properties):
            dtype = np.dtype(
                [
                    (f"p{i}", p.value_type.newbyteorder(order))
                    for i, p in enumerate(element.properties)
                ]
            )
            if offset + element.count * dtype.itemsize > len(data):
                raise _ply_truncated(element)
            records = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
            result[element.name] = {
                p.name: records[f"p{i}"] for i, p in enumerate(element.properties)
            }
            offset += element.count * dtype.itemsize
        else:
            result[element.name], offset = _read_binary_list_element(data, offset, element, order)
    return result


def _read_binary_list_element(
    data: _FileData, offset: int, element: _PlyElement, order: _ByteOrder
) -> tuple[dict, int]:
    """Read an element with list properties.

    Fast path: assume every record's lists are as long as the first record's
    (true for all-triangle meshes), read them through one structured dtype and
    verify the assumption. Otherwise fall back to the general reader.
    """
    if element.count == 0:
        return {}, offset
    props = element.properties
    first_counts: list[int] = []
    position = offset
    for prop in props:  # walk the first record to learn its list lengths
        if prop.count_type is not None:
            count = _unpack_count(data, position, prop.count_type, order, element)
            first_counts.append(count)
            position += prop.count_type.itemsize + count * prop.value_type.itemsize
        else:
            position += prop.value_type.itemsize
    # (name, type) for scalars and list counts, (name, item type, (length,)) for list items
    fields: list[tuple[str, np.dtype] | tuple[str, np.dtype, tuple[int]]] = []
    lengths = iter(first_counts)
    for i, prop in enumerate(props):
        if prop.count_type is not None:
            fields.append((f"c{i}", prop.count_type.newbyteorder(order)))
            fields.append((f"p{i}", prop.value_type.newbyteorder(order), (next(lengths),)))
        else:
            fields.append((f"p{i}", prop.value_type.newbyteorder(order)))
    dtype = np.dtype(fields)
    end = offset + element.count * dtype.itemsize
    if end > len(data):
        return _read_binary_list_element_slow(data, offset, element, order)
    records = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
    lengths = iter(first_counts)
    columns: dict = {}
    for i, prop in enumerate(props):
        if not prop.is_list:
            columns[prop.name] = records[f"p{i}"]
            continue
        length = next(lengths)
        if not (records[f"c{i}"] == length).all():
            return _read_binary_list_element_slow(data, offset, element, order)
        items = records[f"p{i}"]
        items = items.astype(np.int64) if prop.value_type.kind in "iu" else items.copy()
        columns[prop.name] = (_uniform_counts(element.count, length), items.reshape(-1))
    return columns, end


def _uniform_counts(record_count: int, length: int) -> np.ndarray:
    """Read-only ``(record_count,) int64`` array of one repeated value, using no memory."""
    return np.broadcast_to(np.int64(length), (record_count,))


def _unpack_count(
    data: _FileData, position: int, count_type: np.dtype, order: _ByteOrder, element: _PlyElement
) -> int:
    """Read one list length of type ``count_type`` at byte ``position``."""
    if position + count_type.itemsize > len(data):
        raise _ply_truncated(element)
    count = int(np.frombuffer(data, count_type.newbyteorder(order), 1, position)[0])
    if count < 0:
        raise MeshFormatError(
            f"The PLY '{element.name}' element has a list with a negative length ({count}); "
            "the file is garbled."
        )
    return count


_STRUCT_CODES = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I"}


def _read_binary_list_element_slow(
    data: _FileData, offset: int, element: _PlyElement, order: _ByteOrder
) -> tuple[dict, int]:
    """General binary reader for lists of varying length (e.g. mixed triangles and quads).

    Record boundaries depend on each record's list lengths, so one Python pass
    over the records collects the lengths (per record, not per value); every
    value is then gathered with vectorised numpy indexing.
    """
    props = element.properties
    fixed_size = sum(p.value_type.itemsize for p in props if not p.is_list)
    list_props = [(p, p.count_type) for p in props if p.count_type is not None]
    lengths: list[int] = []
    append = lengths.append
    position = offset
    # the element has a list property, so a lone property is that list
    lone = props[0] if len(props) == 1 else None
    try:
        if lone is not None and lone.count_type is not None and lone.count_type.itemsize == 1:
            # the usual face layout: one uchar count followed by the indices
            item_size = lone.value_type.itemsize
            signed = lone.count_type.kind == "i"
            for _ in range(element.count):
                count = data[position]
                if signed and count > 127:
                    raise _negative_list_length(element)
                append(count)
                position += 1 + count * item_size
        else:
            steps = [
                (p.value_type.itemsize, None)
                if p.count_type is None
                else (
                    p.value_type.itemsize,
                    struct.Struct(order + _STRUCT_CODES[p.count_type.str[1:]]),
                )
                for p in props
            ]
            for _ in range(element.count):
                for size, reader in steps:
                    if reader is None:
                        position += size
                        continue
                    (count,) = reader.unpack_from(data, position)
                    if count < 0:
                        raise _negative_list_length(element)
                    append(count)
                    position += reader.size + count * size
    except (IndexError, struct.error):
        raise _ply_truncated(element) from None
    if position > len(data):
        raise _ply_truncated(element)
    list_lengths = np.array(lengths, dtype=np.int64).reshape(element.count, len(list_props))
    record_sizes = np.full(element.count, fixed_size, dtype=np.int64)
    for column, (prop, count_type) in enumerate(list_props):
        record_sizes += count_type.itemsize + list_lengths[:, column] * prop.value_type.itemsize
    cursor = offset + _exclusive_cumsum(record_sizes)  # byte offset of each property, advanced
    u8 = np.frombuffer(data, dtype=np.uint8)
    columns: dict = {}
    list_column = 0
    for prop in props:
        value_type = prop.value_type.newbyteorder(order)
        size = value_type.itemsize
        if prop.count_type is not None:
            counts = list_lengths[:, list_column]
            list_column += 1
            first_bytes = np.repeat(cursor + prop.count_type.itemsize, counts)
            within = np.arange(first_bytes.size, dtype=np.int64)
            within -= np.repeat(_exclusive_cumsum(counts), counts)
            first_bytes += within * size
            items = u8[(first_bytes[:, None] + np.arange(size)).reshape(-1)].view(value_type)
            items = items.astype(np.int64) if value_type.kind in "iu" else items
            columns[prop.name] = (counts, items)
            cursor = cursor + prop.count_type.itemsize + counts * size
        else:
            columns[prop.name] = u8[(cursor[:, None] + np.arange(size)).reshape(-1)].view(
                value_type
            )
            cursor = cursor + size
    return columns, position


def _negative_list_length(element: _PlyElement) -> MeshFormatError:
    return MeshFormatError(
        f"The PLY '{element.name}' element has a list with a negative length; the file is garbled."
    )


def _read_ply_ascii(data: _FileData, header: _PlyHeader) -> dict[str, dict]:
    """Read the vertex and face elements of an ASCII PLY (a stream of numbers)."""
    body = bytes(data[header.data_offset :])
    tokens = _parse_numbers(body, np.float64, _count_tokens(body), "PLY data")
    position = 0
    result: dict[str, dict] = {}
    for element in header.elements:
        if "vertex" in result and "face" in result:
            break
        result[element.name], position = _read_ascii_element(tokens, position, element)
    return result


def _read_ascii_element(tokens: np.ndarray, start: int, element: _PlyElement) -> tuple[dict, int]:
    if element.count == 0:
        return {}, start
    props = element.properties
    # learn the record layout from the first record
    first_counts: list[int] = []
    position = start
    for prop in props:
        if prop.is_list:
            if position >= tokens.size:
                raise _ply_truncated(element)
            first_counts.append(_ascii_count(tokens[position], element))
            position += 1 + first_counts[-1]
        else:
            position += 1
    record_length = position - start
    end = start + element.count * record_length
    if end <= tokens.size and element.count:
        table = tokens[start:end].reshape(element.count, record_length)
        column = 0
        columns: dict = {}
        list_number = 0
        uniform = True
        for prop in props:
            if prop.is_list:
                k = first_counts[list_number]
                list_number += 1
                if not (table[:, column] == k).all():
                    uniform = False
                    break
                counts = _uniform_counts(element.count, k)
                columns[prop.name] = (
                    counts,
                    _ascii_values(table[:, column + 1 : column + 1 + k].reshape(-1), prop, element),
                )
                column += 1 + k
            else:
                columns[prop.name] = _ascii_values(table[:, column], prop, element)
                column += 1
        if uniform:
            return columns, end
    return _read_ascii_element_slow(tokens, start, element)


def _ascii_count(value: float, element: _PlyElement) -> int:
    if not (value >= 0 and float(value).is_integer()):
        raise MeshFormatError(
            f"The PLY '{element.name}' element has an invalid list length ({value!r}); the file "
            "is garbled."
        )
    return int(value)


def _ascii_values(values: np.ndarray, prop: _PlyProperty, element: _PlyElement) -> np.ndarray:
    if prop.value_type.kind in "iu":
        if values.size and not (np.mod(values, 1) == 0).all():
            raise MeshFormatError(
                f"The PLY '{element.name}' property '{prop.name}' is declared as whole numbers "
                "but holds fractional values; the file is garbled."
            )
        return values.astype(np.int64)
    return values


def _read_ascii_element_slow(
    tokens: np.ndarray, start: int, element: _PlyElement
) -> tuple[dict, int]:
    """ASCII reader for varying list lengths: one pass to find record boundaries."""
    values = tokens.tolist()  # Python floats index much faster than numpy scalars
    record_starts = np.empty(element.count, dtype=np.int64)
    list_count_rows: list[int] = []
    is_list = [p.is_list for p in element.properties]
    position = start
    try:
        for record in range(element.count):
            record_starts[record] = position
            for prop_is_list in is_list:
                if prop_is_list:
                    count = values[position]
                    if not (count >= 0 and count.is_integer()):
                        raise MeshFormatError(
                            f"The PLY '{element.name}' element has an invalid list length "
                            f"({count!r}); the file is garbled."
                        )
                    list_count_rows.append(int(count))
                    position += 1 + int(count)
                else:
                    position += 1
    except IndexError:
        raise _ply_truncated(element) from None
    if position > tokens.size:
        raise _ply_truncated(element)
    list_counts = np.array(list_count_rows, dtype=np.int64).reshape(element.count, -1)
    columns: dict = {}
    cursor = record_starts.copy()
    list_number = 0
    for prop in element.properties:
        if prop.is_list:
            counts = list_counts[:, list_number]
            list_number += 1
            items = _ragged_gather(tokens, cursor + 1, counts)
            columns[prop.name] = (counts, _ascii_values(items, prop, element))
            cursor += 1 + counts
        else:
            columns[prop.name] = _ascii_values(tokens[cursor], prop, element)
            cursor += 1
    return columns, position


# --------------------------------------------------------------------------- OBJ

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


def _line_bounds(buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start offsets and newline positions (or buffer end) of every line."""
    newlines = np.flatnonzero(buf == 10)
    starts = np.concatenate([[0], newlines + 1])
    ends = np.concatenate([newlines, [buf.size]])
    if starts[-1] == buf.size:  # file ends with a newline: no trailing empty line
        starts, ends = starts[:-1], ends[:-1]
    return starts, ends


def _select_lines(
    buf: np.ndarray, starts: np.ndarray, ends: np.ndarray, chosen: np.ndarray
) -> bytes:
    """Bytes of the chosen lines, each terminated by a newline, in order."""
    delta = np.zeros(buf.size + 1, dtype=np.int8)
    delta[starts[chosen]] += 1
    delta[np.minimum(ends[chosen] + 1, buf.size)] -= 1
    mask = np.cumsum(delta[:-1], dtype=np.int8).astype(bool)
    text = buf[mask]
    if text.size and text[-1] != 10:
        text = np.append(text, np.uint8(10))
    return text.tobytes()


def _blank_trailing_comments(buf: np.ndarray, starts: np.ndarray, comment: int) -> None:
    """Replace ``# ...`` at the end of lines with spaces (in place)."""
    marks = np.flatnonzero(buf == comment)
    if marks.size == 0:
        return
    line_of_mark = np.searchsorted(starts, marks, side="right") - 1
    first_in_line = np.concatenate([[True], line_of_mark[1:] != line_of_mark[:-1]])
    marks, line_of_mark = marks[first_in_line], line_of_mark[first_in_line]
    newlines = np.flatnonzero(buf == 10)
    line_ends = np.concatenate([newlines, [buf.size]])
    stop = line_ends[np.searchsorted(line_ends, marks)]
    delta = np.zeros(buf.size + 1, dtype=np.int8)
    delta[marks] += 1
    delta[stop] -= 1
    in_comment = np.cumsum(delta[:-1], dtype=np.int8).astype(bool)
    buf[in_comment] = 32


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
            "surface mesh). Please upload a meshed surface."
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


# --------------------------------------------------------------------------- OFF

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
            "surface mesh). Please upload a meshed surface."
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


# --------------------------------------------------------------------------- STL

_STL_BINARY_DTYPE = np.dtype(
    [("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")]
)
_STL_NOTE = "STL stores each triangle's corners separately: 3 vertices per face, not merged"


def _stl_is_binary(head: bytes, size: int) -> bool:
    if size >= 84:
        (triangle_count,) = struct.unpack_from("<I", head, 80)
        if size == 84 + 50 * triangle_count:
            return True
    return False


def _sniff_stl(head: bytes, size: int) -> None:
    _reject_empty(size, "stl")
    if _stl_is_binary(head, size):
        return
    _reject_foreign_magic(head, "stl")
    if head.lstrip()[:5].lower() == b"solid" and _is_probably_text(head):
        return  # ASCII STL
    if size < 84:
        raise MeshFormatError(
            f"This is not an STL file: it is {size} bytes, too small for a binary STL "
            "(at least 84 bytes) and it does not start with 'solid' like a text STL."
        )
    (triangle_count,) = struct.unpack_from("<I", head, 80)
    expected = 84 + 50 * triangle_count
    problem = "truncated" if size < expected else "damaged"
    raise MeshFormatError(
        f"This binary STL file is {problem}: its header announces "
        f"{_plural(triangle_count, 'triangle')}, which take exactly {expected:,} bytes, but the "
        f"file is {size:,} bytes."
    )


def _load_stl(data: _FileData) -> LoadedMesh:
    _sniff_stl(data[:SNIFF_HEAD_BYTES], len(data))
    if _stl_is_binary(data[:SNIFF_HEAD_BYTES], len(data)):
        (triangle_count,) = struct.unpack_from("<I", data, 80)
        records = np.frombuffer(data, dtype=_STL_BINARY_DTYPE, count=triangle_count, offset=84)
        vertices = np.asarray(records["corners"], dtype=np.float64).reshape(-1, 3)
        del records
    else:
        data = bytes(data)
        vertex_text = b"\n".join(re.findall(rb"(?mi)^\s*vertex\s+([^\r\n]*)", data))
        if vertex_text:
            vertex_text += b"\n"
        vertex_buf = np.frombuffer(vertex_text, dtype=np.uint8)
        per_line = _tokens_per_line(vertex_buf, np.flatnonzero(vertex_buf == 10))
        values = _parse_numbers(vertex_text, np.float64, int(per_line.sum()), "STL vertices")
        if per_line.size and not (per_line == 3).all():
            raise MeshFormatError(
                "An STL 'vertex' line does not hold exactly 3 coordinates; the file is garbled."
            )
        facet_count = len(re.findall(rb"(?mi)^\s*facet\b", data))
        if per_line.size != 3 * facet_count:
            raise MeshFormatError(
                f"This text STL file is garbled or truncated: it has {facet_count:,} facets "
                f"but {per_line.size:,} vertices (every facet needs exactly 3)."
            )
        vertices = values.reshape(-1, 3)
    face_count = len(vertices) // 3
    flat = np.arange(3 * face_count, dtype=np.int64)
    counts = np.full(face_count, 3, dtype=np.int64)
    return _finish(vertices, flat, counts, None, None, [_STL_NOTE], "stl", indices_checked=True)


# --------------------------------------------------------------------------- glTF / GLB

_GLB_JSON_CHUNK = 0x4E4F534A


def _sniff_glb(head: bytes, size: int) -> None:
    _reject_empty(size, "glb")
    _reject_foreign_magic(head, "glb")
    if head.lstrip()[:1] == b"{":
        raise MeshFormatError(
            "This looks like a text glTF file (.gltf), not a binary GLB file; upload it with "
            "the .gltf extension."
        )
    if size < 20 or not head.startswith(b"glTF"):
        raise MeshFormatError(
            "This is not a GLB file: a GLB file starts with the bytes 'glTF', this one starts "
            f"with {head[:8]!r}."
        )
    version, declared_length, json_length, chunk_type = struct.unpack_from("<4I", head, 4)
    if version != 2:
        raise MeshFormatError(
            f"This GLB file is glTF version {version}; only version 2 is supported."
        )
    if declared_length != size:
        problem = "truncated" if size < declared_length else "damaged"
        raise MeshFormatError(
            f"This GLB file is {problem}: its header says it is {declared_length:,} bytes long, "
            f"but the file is {size:,} bytes."
        )
    if chunk_type != _GLB_JSON_CHUNK or 20 + json_length > size:
        raise MeshFormatError(
            "This GLB file is damaged: its first chunk is not a valid JSON chunk."
        )


def _sniff_gltf(head: bytes, size: int) -> None:
    _reject_empty(size, "gltf")
    _reject_foreign_magic(head, "gltf")
    if not head.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
        raise MeshFormatError(
            "This is not a glTF file: a .gltf file is JSON text starting with '{', this one "
            f"starts with {head[:8]!r}."
        )


def _gltf_json(document: bytes) -> dict:
    try:
        tree = json.loads(document.decode("utf-8-sig"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MeshFormatError(f"The glTF JSON is invalid: {exc}.") from None
    if not isinstance(tree, dict):
        raise MeshFormatError("The glTF JSON is invalid: it is not a JSON object.")
    return tree


def _draco_available() -> bool:
    import importlib.util

    return importlib.util.find_spec("DracoPy") is not None


# Compressed-geometry extensions, with a check that a decoder is installed. Without one
# trimesh would silently return all-zero placeholder coordinates.
_GLTF_COMPRESSION_EXTENSIONS: dict[str, Callable[[], bool]] = {
    "KHR_draco_mesh_compression": _draco_available,
    "EXT_meshopt_compression": lambda: False,
    "KHR_meshopt_compression": lambda: False,
}


def _check_gltf_self_contained(tree: dict, fmt: str) -> None:
    for buffer in tree.get("buffers", []) or []:
        uri = buffer.get("uri") if isinstance(buffer, dict) else None
        if uri is not None and not str(uri).startswith("data:"):
            raise MeshFormatError(
                f"This {_DISPLAY_NAMES[fmt]} file keeps its geometry in a separate file "
                f"({str(uri)[:80]!r}), which was not uploaded. Please upload a single "
                "self-contained file: a .glb, or a .gltf with embedded data."
            )
    if not tree.get("meshes"):
        raise MeshFormatError(
            f"This {_DISPLAY_NAMES[fmt]} file contains no triangle mesh (no 'meshes' entry)."
        )
    used = set(tree.get("extensionsUsed") or []) | set(tree.get("extensionsRequired") or [])
    for extension in sorted(used & set(_GLTF_COMPRESSION_EXTENSIONS)):
        if not _GLTF_COMPRESSION_EXTENSIONS[extension]():
            raise MeshFormatError(
                f"This {_DISPLAY_NAMES[fmt]} file stores its geometry compressed with "
                f"{extension}, which this server cannot decode. Please export it without "
                "mesh compression."
            )


def _load_glb(data: _FileData) -> LoadedMesh:
    data = bytes(data)
    _sniff_glb(data[:SNIFF_HEAD_BYTES], len(data))
    (json_length,) = struct.unpack_from("<I", data, 12)
    tree = _gltf_json(data[20 : 20 + json_length])
    _check_gltf_self_contained(tree, "glb")
    return _load_gltf_scene(data, tree, "glb")


def _load_gltf(data: _FileData) -> LoadedMesh:
    data = bytes(data)
    _sniff_gltf(data[:SNIFF_HEAD_BYTES], len(data))
    tree = _gltf_json(data)
    _check_gltf_self_contained(tree, "gltf")
    for buffer in tree.get("buffers", []):  # reject undecodable embedded data up front
        uri = buffer.get("uri", "")
        if ";base64," in uri:
            try:
                base64.b64decode(uri.split(";base64,", 1)[1], validate=True)
            except ValueError:
                raise MeshFormatError(
                    "This glTF file's embedded data is not valid base64; the file is damaged."
                ) from None
    return _load_gltf_scene(data, tree, "gltf")


def _visual_kind(geometry: trimesh.Trimesh) -> str | None:
    """``"vertex"`` when a mesh has per-vertex colours, else ``"face"``, ``"texture"`` or None."""
    visual = geometry.visual
    assert visual is not None  # a Trimesh always has visuals: its setter fills in ColorVisuals
    return visual.kind


def _load_gltf_scene(data: bytes, tree: dict, fmt: str) -> LoadedMesh:
    import trimesh  # heavy import, only needed for glTF

    scene = trimesh.load_scene(io.BytesIO(data), file_type=fmt, process=False, skip_materials=True)
    instances = []
    for node in sorted(scene.graph.nodes_geometry):
        transform, geometry_name = scene.graph[node]
        geometry = scene.geometry.get(geometry_name)
        if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
            instances.append((node, np.asarray(transform, dtype=np.float64), geometry))
    if not instances:
        raise MeshFormatError(
            f"This {_DISPLAY_NAMES[fmt]} file contains no triangle mesh (only points, lines or "
            "empty nodes)."
        )
    vertex_blocks, face_blocks, color_blocks = [], [], []
    offset = 0
    mirrored = 0
    any_colors = any(_visual_kind(g) == "vertex" for _, _, g in instances)
    for _, transform, geometry in instances:
        vertices = np.asarray(geometry.vertices, dtype=np.float64)
        vertices = vertices @ transform[:3, :3].T + transform[:3, 3]
        faces = np.asarray(geometry.faces, dtype=np.int64)
        _check_polygon_indices(faces.reshape(-1), np.full(len(faces), 3), len(vertices))
        if np.linalg.det(transform[:3, :3]) < 0:
            faces = faces[:, ::-1]  # a mirroring transform flips the winding
            mirrored += 1
        vertex_blocks.append(vertices)
        face_blocks.append(faces + offset)
        offset += len(vertices)
        if any_colors:
            if _visual_kind(geometry) == "vertex":
                # only ColorVisuals report the "vertex" kind (TextureVisuals are "texture")
                visual = cast("trimesh.visual.ColorVisuals", geometry.visual)
                color_blocks.append(np.asarray(visual.vertex_colors, dtype=np.uint8))
            else:
                color_blocks.append(np.full((len(vertices), 4), 255, dtype=np.uint8))
    notes = [
        f"flattened {_plural(len(instances), 'glTF mesh instance')} into one mesh, applying "
        "node transforms (in node-name order; primitives kept separate, vertices not merged)"
    ]
    if mirrored:
        notes.append(f"reversed the triangle winding of {_plural(mirrored, 'mirrored instance')}")
    if any_colors and any(_visual_kind(g) != "vertex" for _, _, g in instances):
        notes.append("instances without vertex colours were given white")
    if tree.get("materials") or tree.get("textures"):
        notes.append("ignored materials and textures")
    vertices = np.concatenate(vertex_blocks)
    faces = np.concatenate(face_blocks)
    colors = np.concatenate(color_blocks) if any_colors else None
    return _finish(
        vertices,
        faces.reshape(-1),
        np.full(len(faces), 3, dtype=np.int64),
        colors,
        "m",
        notes,
        fmt,
        indices_checked=True,
    )


_SNIFFERS: dict[str, Callable[[bytes, int], None]] = {
    "ply": _sniff_ply,
    "obj": _sniff_obj,
    "stl": _sniff_stl,
    "off": _sniff_off,
    "glb": _sniff_glb,
    "gltf": _sniff_gltf,
}
_LOADERS: dict[str, Callable[[_FileData], LoadedMesh]] = {
    "ply": _load_ply,
    "obj": _load_obj,
    "stl": _load_stl,
    "off": _load_off,
    "glb": _load_glb,
    "gltf": _load_gltf,
}
