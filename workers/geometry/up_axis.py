"""Which way is up in a scan: the curator's word, the file's convention, or an estimate.

Pictures are rendered with the world's up pointing up in the image, so a scan drawn with the
wrong up comes out on its side or upside down (a Y-up bust rendered Z-up). The order of trust:

1. the curator's ``up_axis`` on the scan (upload field or ``PATCH /scans/{id}``);
2. the file format's convention: glTF is Y-up by its specification (glTF 2.0 §3.4);
3. an estimate from the geometry (:func:`estimate_up_axis`), for STL, OBJ, PLY and OFF, which
   carry no convention (photogrammetry exports are mostly Y-up, CAD and the generator Z-up).

The estimate keeps to the six signed coordinate axes: scans are exported aligned to one of
them, and a tilted estimate would tilt every picture.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "DEFAULT_UP_AXIS",
    "FORMAT_UP_AXES",
    "UP_AXES",
    "UP_AXIS_CHOICES",
    "UpAxis",
    "axis_vector",
    "declared_up_axis",
    "estimate_up_axis",
    "resolve_up_axis",
]

#: The axes a scan's up may be, as a curator writes them.
UP_AXES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")
#: What a curator may write: an axis, or ``auto`` for the file's convention or the estimate.
UP_AXIS_CHOICES: tuple[str, ...] = (*UP_AXES, "auto")
#: Up when nothing says otherwise: the generator's and most CAD tools' frame.
DEFAULT_UP_AXIS: str = "+z"
#: Formats whose specification fixes the up axis.
FORMAT_UP_AXES: dict[str, str] = {"gltf": "+y", "glb": "+y"}

# a run is at least this many times longer than its next extent (mouldings, moulds, bucks)
_ELONGATED = 2.0
# an open base: the boundary's centroid this far (in extents) below the vertices' centroid
_OPEN_BASE_OFFSET = 0.25
# a flat base: this share of the area faces straight down, at the bottom
_FLAT_BASE_AREA = 0.02


class UpAxis(NamedTuple):
    """The up axis a scan's pictures use, and why (``source``: curator, file or estimate)."""

    axis: str
    source: str
    reason: str

    @property
    def vector(self) -> np.ndarray:
        return axis_vector(self.axis)


def axis_vector(axis: str) -> np.ndarray:
    """The unit vector of ``"+x"`` .. ``"-z"``; a ValueError for anything else."""
    if axis not in UP_AXES:
        raise ValueError(f"up_axis must be one of {', '.join(UP_AXES)}, not {axis!r}")
    vector = np.zeros(3)
    vector["xyz".index(axis[1])] = 1.0 if axis[0] == "+" else -1.0
    return vector


def _name(index: int, sign: float) -> str:
    return ("+" if sign > 0 else "-") + "xyz"[index]


def _boundary_vertices(faces: np.ndarray) -> np.ndarray:
    sides = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(sides, axis=0, return_counts=True)
    return np.unique(unique[counts == 1])


def estimate_up_axis(vertices: np.ndarray, faces: np.ndarray) -> UpAxis:
    """Guess the up axis of a scan from its shape.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int

    Returns
    -------
    UpAxis
        ``source = "estimate"``, with the rule that decided in ``reason``:

        - a **run** (the longest extent at least twice the next): an architectural run lies
          horizontal, so up is not its axis; :data:`DEFAULT_UP_AXIS` unless that is the run,
          else the other short axis;
        - an **open base** (a scan of a bust or statue, open where it stood): up points away
          from the centroid of the boundary edges, if that lies at least a quarter of the
          extent off the centroid along one axis;
        - a **flat base**: the signed axis whose bottom faces (normals within 10° of straight
          down, in the lowest 2 % of the extent) hold the most area, at least 2 %, along an
          extent of at least 30 % of the largest (so a plate's faces are not a base), the
          default axis if its base holds at least 80 % of that;
        - otherwise :data:`DEFAULT_UP_AXIS`.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if len(v) == 0 or len(f) == 0:
        return UpAxis(DEFAULT_UP_AXIS, "estimate", "no faces: the default")
    used = np.unique(f)
    extent = np.ptp(v[used], axis=0)
    if extent.max() <= 0:
        return UpAxis(DEFAULT_UP_AXIS, "estimate", "no extent: the default")
    order = np.argsort(extent)[::-1]
    if extent[order[0]] >= _ELONGATED * extent[order[1]]:
        run = int(order[0])
        default = "xyz".index(DEFAULT_UP_AXIS[1])
        up = DEFAULT_UP_AXIS if run != default else _name(int(order[1]), 1.0)
        return UpAxis(up, "estimate", f"a run along {'xyz'[run]}: kept horizontal")
    centroid = v[used].mean(axis=0)
    boundary = _boundary_vertices(f)
    if len(boundary) >= 3:
        offset = (v[boundary].mean(axis=0) - centroid) / np.maximum(extent, 1e-300)
        axis = int(np.argmax(np.abs(offset)))
        if abs(offset[axis]) >= _OPEN_BASE_OFFSET:
            up = _name(axis, -np.sign(offset[axis]))
            return UpAxis(up, "estimate", "an open base: up points away from the open boundary")
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    normal = np.divide(cross, 2 * area[:, None], out=np.zeros_like(cross), where=area[:, None] > 0)
    centre = (a + b + c) / 3
    shares: dict[str, float] = {}
    for axis in range(3):
        if extent[axis] < 0.3 * extent.max():
            continue
        for sign in (1.0, -1.0):  # the base's outward normal is -up
            down = -sign * normal[:, axis] > np.cos(np.radians(10))
            height = sign * (centre[:, axis] - centroid[axis])
            bottom = height <= height.min() + 0.02 * extent[axis] if len(height) else down
            shares[_name(axis, sign)] = float(area[down & bottom].sum())
    if shares and max(shares.values()) >= _FLAT_BASE_AREA * area.sum():
        best = max(shares, key=lambda name: shares[name])
        # a near tie (a box, a plinth on a plinth) keeps the default frame
        if shares.get(DEFAULT_UP_AXIS, 0.0) >= 0.8 * shares[best]:
            best = DEFAULT_UP_AXIS
        return UpAxis(best, "estimate", "a flat base: up points away from it")
    return UpAxis(DEFAULT_UP_AXIS, "estimate", "no base or run found: the default")


def declared_up_axis(declared: str | None, fmt: str) -> UpAxis | None:
    """The curator's axis if given, else the format's convention, else ``None`` (estimate).

    Parameters
    ----------
    declared : str or None
        The scan's ``up_axis`` (one of :data:`UP_AXES`), ``None`` or ``"auto"`` for none.
    fmt : str
        The file format (``"stl"``, ``"glb"``, ...).
    """
    if declared not in (None, "auto"):
        axis_vector(str(declared))  # refuses a bad value
        return UpAxis(str(declared), "curator", "set on the scan")
    if fmt.lower() in FORMAT_UP_AXES:
        axis = FORMAT_UP_AXES[fmt.lower()]
        return UpAxis(axis, "file", f"{fmt.upper()} fixes {axis} as up by its specification")
    return None


def resolve_up_axis(
    declared: str | None, fmt: str, vertices: np.ndarray, faces: np.ndarray
) -> UpAxis:
    """:func:`declared_up_axis`, else :func:`estimate_up_axis` of ``vertices, faces``
    (which should share their corners: a triangle soup is all boundary)."""
    return declared_up_axis(declared, fmt) or estimate_up_axis(vertices, faces)
