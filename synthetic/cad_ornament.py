"""Ornament made the way a CAD or modelling tool makes it (issue 18): booleans and extrusions
with manifold3d, so the triangulation is a CAD exporter's (long thin triangles, large flat
faces, no noise), unlike the generator's dense even scans.

Each family repeats along +x with a known period; the relief faces +z, the profile runs up
+y. :func:`cad_ornament` builds one piece, optionally turned into an arbitrary pose;
:func:`cad_negatives` the pieces where no motif may be cut (a plain moulding, a single
rosette on a plate, a run of different rosettes).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import manifold3d as m3d
import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["CAD_FAMILIES", "CadPiece", "cad_negatives", "cad_ornament", "cad_set"]

#: Plate thickness behind the ornament, mm.
_PLATE = 12.0


@dataclass(frozen=True)
class CadPiece:
    """One CAD-made piece: mesh, its repeat (``period`` mm along ``axis``; NaN and no axis
    for a negative) and what it is."""

    name: str
    vertices: np.ndarray  # (n, 3) float64, mm
    faces: np.ndarray  # (m, 3) int64
    period: float
    axis: np.ndarray  # (3,) unit, the repeat direction in the piece's pose
    family: str


def _mesh(solid: m3d.Manifold) -> tuple[np.ndarray, np.ndarray]:
    mesh = solid.to_mesh()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    return vertices, np.asarray(mesh.tri_verts, dtype=np.int64)


def _plate(length: float, height: float) -> m3d.Manifold:
    return m3d.Manifold.cube((length, height, _PLATE))


def _raised(section: m3d.CrossSection, proud: float) -> m3d.Manifold:
    """A 2D shape in the plate's front (xy) extruded ``proud`` mm out of it."""
    return m3d.Manifold.extrude(section, proud).translate((0.0, 0.0, _PLATE - 0.01))


def _sunk(section: m3d.CrossSection, depth: float) -> m3d.Manifold:
    """A 2D shape in the front, as a cutter ``depth`` mm into the plate."""
    return m3d.Manifold.extrude(section, depth + 1.0).translate((0.0, 0.0, _PLATE - depth))


def _pointed_arch(x0: float, width: float, spring: float, bottom: float) -> m3d.CrossSection:
    """An equilateral Gothic arch: jambs from ``bottom`` to ``spring``, two arcs of radius
    ``width`` centred on the springing points, meeting at the apex."""
    left = [(x0 + width + width * np.cos(t), spring + width * np.sin(t))
            for t in np.linspace(np.pi, 2 * np.pi / 3, 24)]  # fmt: skip
    right = [(x0 + width * np.cos(t), spring + width * np.sin(t))
             for t in np.linspace(np.pi / 3, 0.0, 24)[1:]]  # fmt: skip
    outline = [(x0, bottom), *left, *right, (x0 + width, bottom)]
    return m3d.CrossSection([outline[::-1]])  # counter-clockwise: filled


def arcade(repeats: int, period: float) -> m3d.Manifold:
    """Blind Gothic arcade: pointed arches sunk into the plate, each framed by a raised rim."""
    width, bottom = 0.62 * period, 0.12 * period
    spring = bottom + 0.9 * period
    height = spring + width * np.sin(np.pi / 3) + 0.3 * period
    solid = _plate(repeats * period, height)
    for i in range(repeats):
        x0 = (i + 0.5) * period - width / 2
        arch = _pointed_arch(x0, width, spring, bottom)
        rim = arch.offset(0.06 * period, m3d.JoinType.Miter) - arch
        solid = solid + _raised(rim, 3.0) - _sunk(arch, 5.0)
    return solid


def dentils(repeats: int, period: float) -> m3d.Manifold:
    """A dentil course: proud blocks with gaps, under a plain fillet."""
    height = 1.6 * period
    solid = _plate(repeats * period, height)
    block = m3d.CrossSection.square((0.6 * period, 0.9 * period))
    for i in range(repeats):
        solid = solid + _raised(block.translate(((i + 0.2) * period, 0.15 * period)), 0.5 * period)
    fillet = m3d.CrossSection.square((repeats * period, 0.25 * period))
    return solid + _raised(fillet.translate((0.0, 1.2 * period)), 0.25 * period)


def fret(repeats: int, period: float) -> m3d.Manifold:
    """A Greek key: one meander unit of bars (width period / 10) per period, joined by a
    continuous bottom bar."""
    w, p = 0.1 * period, period
    bars = [
        (0.0, 0.0, p, w),  # bottom, runs through every unit
        (0.0, 0.0, w, 0.8 * p),  # left upright
        (0.0, 0.7 * p, 0.7 * p, w),  # top
        (0.6 * p, 0.3 * p, w, 0.5 * p),  # right upright, hanging from the top
        (0.3 * p, 0.3 * p, 0.4 * p, w),  # inner bar
        (0.3 * p, 0.3 * p, w, 0.25 * p),  # inner upright
    ]
    unit = m3d.CrossSection.batch_boolean(
        [m3d.CrossSection.square((bw, bh)).translate((x, y)) for x, y, bw, bh in bars],
        m3d.OpType.Add,
    )
    sections = [unit.translate((i * p, 0.15 * p)) for i in range(repeats)]
    solid = _plate(repeats * p, 1.1 * p)
    return solid + _raised(m3d.CrossSection.batch_boolean(sections, m3d.OpType.Add), 0.12 * p)


def _rosette(cx: float, cy: float, radius: float, petals: int) -> m3d.CrossSection:
    petal = m3d.CrossSection.circle(1.0, 32).scale((0.45 * radius, 0.18 * radius))
    parts = [m3d.CrossSection.circle(0.25 * radius, 32)]
    for j in range(petals):
        parts.append(petal.translate((0.5 * radius, 0.0)).rotate(360.0 * j / petals))
    return m3d.CrossSection.batch_boolean(parts, m3d.OpType.Add).translate((cx, cy))


def rosettes(repeats: int, period: float, petals: Callable[[int], int] = lambda i: 8):
    """Rosettes in sunk square panels, one a period (``petals(i)`` petals for the i-th)."""
    height = 1.2 * period
    solid = _plate(repeats * period, height)
    panel = m3d.CrossSection.square((0.8 * period, 0.8 * period))
    for i in range(repeats):
        cx, cy = (i + 0.5) * period, 0.6 * period
        solid = solid - _sunk(panel.translate((cx - 0.4 * period, cy - 0.4 * period)), 3.0)
        flower = _rosette(cx, cy, 0.34 * period, petals(i))
        solid = solid + m3d.Manifold.extrude(flower, 4.0).translate((0, 0, _PLATE - 3.01))
        boss = m3d.Manifold.sphere(0.09 * period, 24).translate((cx, cy, _PLATE + 1.0))
        solid = solid + boss
    return solid


#: Family name -> builder(repeats, period).
CAD_FAMILIES: dict[str, Callable[[int, float], m3d.Manifold]] = {
    "arcade": arcade,
    "dentil": dentils,
    "fret": fret,
    "rosette": rosettes,
}


def _posed(vertices: np.ndarray, rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
    if rng is None:
        return vertices, np.array([1.0, 0.0, 0.0])
    rotation = Rotation.random(random_state=rng)
    moved = rotation.apply(vertices - vertices.mean(axis=0)) + rng.uniform(-500, 500, 3)
    return moved, rotation.apply([1.0, 0.0, 0.0])


def cad_ornament(
    family: str, repeats: int, period: float, *, pose_seed: int | None = None
) -> CadPiece:
    """One CAD-made piece of ``family`` with ``repeats`` motifs of ``period`` mm; turned
    into a random pose when ``pose_seed`` is given (otherwise the repeat runs along +x)."""
    if family not in CAD_FAMILIES:
        raise ValueError(f"unknown CAD family {family!r}; known: {sorted(CAD_FAMILIES)}")
    solid = CAD_FAMILIES[family](repeats, period)
    vertices, faces = _mesh(solid)
    rng = None if pose_seed is None else np.random.default_rng(pose_seed)
    vertices, axis = _posed(vertices, rng)
    name = f"cad-{family}-{repeats}x{period:g}" + ("" if pose_seed is None else f"-p{pose_seed}")
    return CadPiece(name, vertices, faces, float(period), axis, family)


def cad_negatives() -> list[CadPiece]:
    """Pieces where no motif may be cut: a plain moulding (an extruded cyma profile), one
    rosette on a plate, and a run of rosettes that all differ (4 to 11 petals)."""
    t = np.linspace(0.0, np.pi, 40)
    profile = [(0.0, 0.0), *zip(10.0 + 8.0 * np.sin(t), 40.0 * t / np.pi, strict=True), (0.0, 40.0)]
    cyma = m3d.Manifold.extrude(m3d.CrossSection([profile]), 400.0)  # along z: turn to x
    plain = cyma.rotate((0.0, 90.0, 0.0))
    single = _plate(120.0, 120.0) + _raised(_rosette(60.0, 60.0, 40.0, 8), 4.0)
    varied = rosettes(8, 60.0, petals=lambda i: 4 + i)
    out = []
    for name, solid in (("plain", plain), ("single-rosette", single), ("varied-rosettes", varied)):
        vertices, faces = _mesh(solid)
        out.append(CadPiece(f"cad-negative-{name}", vertices, faces, float("nan"),
                            np.full(3, np.nan), "negative"))  # fmt: skip
    return out


def cad_set(poses: int = 1) -> list[CadPiece]:
    """The CAD-style test set: every family at three sizes (5–9 repeats, 40–90 mm), each
    straight and in ``poses`` random poses."""
    sizes = ((5, 40.0), (7, 60.0), (9, 90.0))
    out = []
    for f, family in enumerate(CAD_FAMILIES):
        for s, (repeats, period) in enumerate(sizes):
            out.append(cad_ornament(family, repeats, period))
            for p in range(poses):
                out.append(cad_ornament(family, repeats, period, pose_seed=100 * f + 10 * s + p))
    return out
