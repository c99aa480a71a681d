"""What every mesh reader shares: the formats and limits, the errors, :class:`LoadedMesh`,
and the first checks on a file (empty, foreign magic numbers, text or binary, declared units).
"""

from __future__ import annotations

import mmap
import re
from collections.abc import Sequence
from typing import NamedTuple, TypeAlias

import numpy as np

from workers.geometry.units import UNIT_WORDS

SUPPORTED_FORMATS: tuple[str, ...] = ("ply", "obj", "stl", "off", "glb", "gltf", "zip")

#: How much of a file :func:`sniff` reads. Headers (PLY, OFF, GLB) must end within it.
SNIFF_HEAD_BYTES = 64 * 1024

_DISPLAY_NAMES = {
    "ply": "PLY",
    "obj": "OBJ",
    "stl": "STL",
    "off": "OFF",
    "glb": "GLB",
    "gltf": "glTF",
    "zip": "zipped OBJ",
}
_FORMAT_NAMES = {
    "ply": "a PLY",
    "obj": "an OBJ",
    "stl": "an STL",
    "off": "an OFF",
    "glb": "a GLB",
    "gltf": "a glTF",
    "zip": "a zip",
}


class MeshFormatError(ValueError):
    """The file is not a readable mesh of the claimed format.

    The message is shown to museum staff as is, so it describes the problem
    with the file in plain words.
    """


class UnsupportedFormatError(MeshFormatError):
    """The file name does not end in one of :data:`SUPPORTED_FORMATS`."""


#: What a point-cloud upload is told to do instead (the service does not reconstruct surfaces).
POINT_CLOUD_ADVICE = (
    "Please reconstruct a surface from the points first (e.g. screened Poisson reconstruction "
    "in MeshLab or CloudCompare, or ball pivoting for a dense, even scan) and upload that mesh "
    "as PLY, OBJ, STL, OFF or glTF."
)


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
            if word in UNIT_WORDS:
                return UNIT_WORDS[word], []
            return None, [
                f"a comment mentions units {word!r}, which is not a known length "
                "unit; units left unknown"
            ]
    return None, []
