"""The public entry points: the format from a file name, :func:`sniff` and :func:`load_mesh`,
which hand a file to its format's sniffer or loader."""

from __future__ import annotations

import contextlib
import mmap
import os
from collections.abc import Callable

from workers.geometry.mesh_io.archive import _load_zip, _sniff_zip
from workers.geometry.mesh_io.common import (
    _FORMAT_NAMES,
    SNIFF_HEAD_BYTES,
    SUPPORTED_FORMATS,
    LoadedMesh,
    MeshFormatError,
    UnsupportedFormatError,
    _checked_format,
    _FileData,
)
from workers.geometry.mesh_io.gltf import _load_glb, _load_gltf, _sniff_glb, _sniff_gltf
from workers.geometry.mesh_io.obj import _load_obj, _sniff_obj
from workers.geometry.mesh_io.off import _load_off, _sniff_off
from workers.geometry.mesh_io.ply import _load_ply, _sniff_ply
from workers.geometry.mesh_io.stl import _load_stl, _sniff_stl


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
    TypeError
        If ``filename`` is neither a string nor an ``os.PathLike``.

    References
    ----------
    None (bookkeeping, no paper): the extensions are those the formats' specifications
    name:

    .. [1] G. Turk, "The PLY Polygon File Format", Stanford University, 1994 (``.ply``).
    .. [2] Wavefront Technologies, "Object Files (.obj)", Appendix B1 of the Advanced
       Visualizer manual (``.obj``).
    .. [3] 3D Systems, Inc., "StereoLithography Interface Specification", 1989 (``.stl``).
    .. [4] The Geomview manual, "OFF Files" (``.off``).
    .. [5] The Khronos Group, "glTF 2.0 Specification", 2017 (``.gltf``, and ``.glb``,
       its binary container).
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

    Returns
    -------
    None
        The check passes by returning; it fails by raising.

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

    References
    ----------
    None (a plausibility check, no paper); each format's sniffer checks the file's start
    against its specification:

    .. [1] G. Turk, "The PLY Polygon File Format", Stanford University, 1994 (``.ply``).
    .. [2] Wavefront Technologies, "Object Files (.obj)", Appendix B1 of the Advanced
       Visualizer manual (``.obj``).
    .. [3] 3D Systems, Inc., "StereoLithography Interface Specification", 1989 (``.stl``).
    .. [4] The Geomview manual, "OFF Files" (``.off``).
    .. [5] The Khronos Group, "glTF 2.0 Specification", 2017 (``.gltf``, and ``.glb``,
       its binary container).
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

    References
    ----------
    None (a file reader, no paper); each format's loader follows its specification:

    .. [1] G. Turk, "The PLY Polygon File Format", Stanford University, 1994 (``.ply``).
    .. [2] Wavefront Technologies, "Object Files (.obj)", Appendix B1 of the Advanced
       Visualizer manual (``.obj``).
    .. [3] 3D Systems, Inc., "StereoLithography Interface Specification", 1989 (``.stl``).
    .. [4] The Geomview manual, "OFF Files" (``.off``).
    .. [5] The Khronos Group, "glTF 2.0 Specification", 2017 (``.gltf``, and ``.glb``,
       its binary container).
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


_SNIFFERS: dict[str, Callable[[bytes, int], None]] = {
    "ply": _sniff_ply,
    "obj": _sniff_obj,
    "stl": _sniff_stl,
    "off": _sniff_off,
    "glb": _sniff_glb,
    "gltf": _sniff_gltf,
    "zip": _sniff_zip,
}
_LOADERS: dict[str, Callable[[_FileData], LoadedMesh]] = {
    "ply": _load_ply,
    "obj": _load_obj,
    "stl": _load_stl,
    "off": _load_off,
    "glb": _load_glb,
    "gltf": _load_gltf,
    "zip": _load_zip,
}
