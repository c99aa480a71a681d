"""Array work shared by the readers: ragged gathers, checks of coordinates and face indices,
fan triangulation of polygons, colour conversion, and packaging the result (``_finish``)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from workers.geometry.mesh_io.common import (
    _DISPLAY_NAMES,
    POINT_CLOUD_ADVICE,
    LoadedMesh,
    MeshFormatError,
    _plural,
)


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
            "surface mesh). " + POINT_CLOUD_ADVICE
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
