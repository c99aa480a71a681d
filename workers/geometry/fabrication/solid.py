"""The one shape every fabrication step passes around: a closed, outward-wound triangle mesh
in millimetres, plus its conversion to and from the manifold3d kernel (float64 meshes).

The print frame, used by every product: X runs along the moulding (the run axis), Y up the
moulding's face (the profile's height), Z out of the wall; the flat back lies on Z = 0, so a
piece printed as it is sits on its back.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from manifold3d import Manifold

__all__ = [
    "DEFAULT_BUILD_VOLUME_MM",
    "Solid",
    "Unprintable",
    "from_manifold",
    "signed_volume",
    "to_manifold",
]

#: A common FDM printer's build volume (x, y, z), mm.
DEFAULT_BUILD_VOLUME_MM: tuple[float, float, float] = (250.0, 210.0, 210.0)


@dataclass(frozen=True)
class Solid:
    """A closed triangle mesh, outward-facing, in mm.

    ``vertices`` (n, 3) float64, ``faces`` (m, 3) int64. ``name`` names the file a job writes
    (``motif``, ``run``, ``piece-03``...); ``info`` carries what made it (JSON-friendly)."""

    vertices: np.ndarray
    faces: np.ndarray
    name: str = "solid"
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): the lower and upper corners of the axis-aligned bounding box."""
        return np.array([self.vertices.min(axis=0), self.vertices.max(axis=0)])

    @property
    def extents(self) -> np.ndarray:
        lo, hi = self.bounds
        return hi - lo

    @property
    def volume(self) -> float:
        return signed_volume(self.vertices, self.faces)


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Divergence-theorem volume: positive for a closed, outward-wound mesh. Each triangle is
    taken relative to the centroid, so large coordinates lose no precision."""
    centre = vertices.mean(axis=0)
    a, b, c = (vertices[faces[:, i]] - centre for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def to_manifold(solid: Solid) -> Manifold:
    """The kernel's manifold of ``solid``; ``ValueError`` naming the kernel's status if the
    mesh is not a closed 2-manifold."""
    import manifold3d

    mesh = manifold3d.Mesh64(  # fresh writable copies: the binding refuses read-only views
        vert_properties=np.array(solid.vertices, dtype=np.float64, order="C"),
        tri_verts=np.array(solid.faces, dtype=np.uint64, order="C"),
    )
    manifold = manifold3d.Manifold(mesh)
    status = manifold.status()
    if status != manifold3d.Error.NoError:
        raise ValueError(f"{solid.name} is not a closed manifold (kernel status {status.name})")
    return manifold


#: Booleans and plane cuts can leave slivers of no area (collinear corners); collapsing edges
#: shorter than this (a hundredth of a micron) removes them and moves nothing a printer sees.
KERNEL_TIDY_MM = 1e-5


def from_manifold(manifold: Manifold, name: str, info: dict[str, Any] | None = None) -> Solid:
    """The kernel's solid as a :class:`Solid`, its zero-area slivers collapsed."""
    mesh = manifold.simplify(KERNEL_TIDY_MM).to_mesh64()
    vertices = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy()
    faces = np.asarray(mesh.tri_verts, dtype=np.int64).copy()
    return Solid(vertices, faces, name, dict(info or {}))


class Unprintable(ValueError):
    """A request that cannot be made into printable files as asked; the message says why
    (the service answers it with a 422)."""
