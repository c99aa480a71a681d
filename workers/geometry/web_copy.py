"""The web copy of an analysed scan: a binary glTF 2.0 (GLB) for a browser 3D viewer.

The analysis's simplification (about 100 k faces) with its saliency, written so a glTF
viewer (three.js's ``GLTFLoader``, ``<model-viewer>``, Blender) shows it upright and in its
own colours, and can toggle a saliency overlay:

* **Frame.** glTF is Y-up (glTF 2.0 §3.4): the scan is turned by a proper rotation (no
  mirror, so the triangles keep their winding) that takes its ``up`` vector to +Y, then
  moved so the centre of its bounding box is the origin. It is **not scaled**: coordinates
  stay in the scan's own units (glTF's nominal unit is the metre; a scan in millimetres
  reads 1000 times too large to a viewer that believes that). ``scenes[0].extras``
  (three.js: ``gltf.scene.userData``) says how to get back: ``units`` and
  ``metres_per_unit`` when the units are known, ``rotation`` R and ``translation`` t with
  ``gltf = R @ scan + t``, ``centre`` (the scan point at the origin), ``extent`` (the
  bounding box sides in the glTF frame, in the units), ``up``, and the saliency range.
* **COLOR_0**, unsigned byte normalised RGBA: the scan's own colours, or plaster grey
  (:data:`PLASTER_RGB`) without them. glTF defines vertex colours as *linear* (glTF 2.0
  §3.7.2.1, "COLOR_n ... linear"), and viewers convert them to sRGB for the screen, so the
  scan's sRGB bytes are converted to linear bytes (:func:`linear_bytes`): written as they
  are they would show washed out. 8 bits of linear light lose some shadow detail: shown
  again in sRGB, a colour comes back within 2 levels of 255 from level 40 up, and the
  darkest levels up to 6 off.
* **_SALIENCY**, float32 SCALAR: the saliency normalised to [0, 1] by this mesh's minimum
  and maximum (all 0 when it is constant). A custom attribute (glTF 2.0 §3.7.2.1:
  application-specific names start with an underscore); three.js exposes it as
  ``geometry.attributes._saliency`` (``GLTFLoader`` lower-cases unknown names).
* **NORMAL**: area-weighted vertex normals. Without them glTF 2.0 §3.7.2.1 makes viewers
  draw flat normals (three.js switches the material to ``flatShading``), so a scan looks
  faceted; with them it is smooth for 12 bytes a vertex (about 0.6 MB at 100 k faces).
* **Material**: one matte, double-sided material (metallic 0, roughness 0.9, base colour
  white, so the vertex colours show as they are). Without a material glTF's default is fully
  metallic, which renders nearly black without an environment map; double-sided because
  many scans are open surfaces seen from behind.

Pure: numpy and trimesh's glTF exporter; no web, database or Celery code. The same input
gives the same bytes.
"""

from __future__ import annotations

import io
import json
import struct
from typing import Any

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray
from trimesh.visual.material import PBRMaterial

from workers.geometry.mesh_check import checked_mesh
from workers.geometry.units import MM_PER_UNIT

__all__ = [
    "PLASTER_RGB",
    "SALIENCY_ATTRIBUTE",
    "glb_json",
    "linear_bytes",
    "rotation_to_y_up",
    "web_copy_glb",
]

#: The colour of a scan without colours: unpainted plaster (sRGB).
PLASTER_RGB: tuple[int, int, int] = (222, 216, 204)
#: The name of the saliency attribute in the GLB (three.js: ``attributes._saliency``).
SALIENCY_ATTRIBUTE = "_SALIENCY"
#: What ``scenes[0].extras["format"]`` says, so a viewer can tell this layout apart.
FORMAT = "heritage-web-copy/1"

_Y = np.array([0.0, 1.0, 0.0])


def _srgb_to_linear_table() -> NDArray[np.uint8]:
    c = np.arange(256, dtype=np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.round(linear * 255.0).astype(np.uint8)


_SRGB_TO_LINEAR = _srgb_to_linear_table()


def linear_bytes(colours: ArrayLike) -> NDArray[np.uint8]:
    """sRGB colour bytes as the linear bytes glTF's ``COLOR_0`` holds (IEC 61966-2-1).

    Parameters
    ----------
    colours : array_like of uint8
        sRGB components, any shape (an alpha channel must be split off first: it is
        linear already).

    Returns
    -------
    numpy.ndarray of uint8
        The same shape: ``round(255 * linear(c / 255))`` for each component ``c``.

    References
    ----------
    .. [1] IEC 61966-2-1:1999, "Default RGB colour space - sRGB" (the transfer function).
    .. [2] The Khronos Group, "glTF 2.0 Specification", 2021, §3.7.2.1 (``COLOR_n`` is
       linear).
    """
    return _SRGB_TO_LINEAR[np.asarray(colours, dtype=np.uint8)]


def rotation_to_y_up(up: ArrayLike) -> NDArray[np.float64]:
    """The proper rotation (determinant +1) that takes the direction ``up`` to +Y.

    The rotation about ``up x Y`` by the angle between them (Rodrigues); when ``up`` is -Y,
    the half turn about X. So +Z up gives the usual Z-up to Y-up turn,
    ``(x, y, z) -> (x, z, -y)``, and +Y up the identity.

    Parameters
    ----------
    up : (3,) array_like of float
        Which way is up in the scan; any non-zero length.

    Returns
    -------
    (3, 3) numpy.ndarray of float64
        R with ``R @ up / |up| = (0, 1, 0)``.

    Raises
    ------
    ValueError
        If ``up`` is not three finite numbers of non-zero length.

    References
    ----------
    .. [1] O. Rodrigues, "Des lois géométriques qui régissent les déplacements d'un système
       solide dans l'espace", J. Math. Pures Appl. 5, 1840 (the axis-angle formula).
    """
    vector = np.asarray(up, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(vector)) if vector.shape == (3,) else 0.0
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"up must be three finite numbers, not all zero; got {up!r}")
    u = vector / norm
    axis = np.cross(u, _Y)
    sine, cosine = float(np.linalg.norm(axis)), float(u @ _Y)
    if sine < 1e-12:
        return np.eye(3) if cosine > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / sine
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    rotation = np.eye(3) + sine * cross + (1.0 - cosine) * (cross @ cross)
    # exact zeros and ones for the six axis directions, so those files carry no 1e-17 noise
    return np.where(np.abs(rotation) < 1e-12, 0.0, rotation)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    corners = vertices[faces]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    flat = faces.reshape(-1)
    sums = np.stack(
        [np.bincount(flat, np.repeat(face_normals[:, c], 3), len(vertices)) for c in range(3)],
        axis=1,
    )
    length = np.linalg.norm(sums, axis=1)
    normals = np.empty_like(sums)
    ok = length > 0
    normals[ok] = sums[ok] / length[ok, None]
    normals[~ok] = _Y  # a vertex of no face with area: any unit vector passes validation
    return normals


def _rgba(vertex_colors: ArrayLike | None, count: int) -> NDArray[np.uint8]:
    if vertex_colors is None:
        rgb = np.tile(np.asarray(PLASTER_RGB, dtype=np.uint8), (count, 1))
    else:
        given = np.asarray(vertex_colors)
        if given.ndim != 2 or given.shape[0] != count or given.shape[1] not in (3, 4):
            raise ValueError(
                f"vertex_colors must be ({count}, 3) or ({count}, 4) uint8; got {given.shape}"
            )
        rgb = np.clip(given[:, :3], 0, 255).astype(np.uint8)
    rgba = np.empty((count, 4), dtype=np.uint8)
    rgba[:, :3] = linear_bytes(rgb)
    rgba[:, 3] = 255
    return rgba


def _rounded(values: ArrayLike) -> list[Any]:
    rounded: list[Any] = np.round(np.asarray(values, dtype=np.float64), 9).tolist()
    return rounded


def web_copy_glb(
    vertices: ArrayLike,
    faces: ArrayLike,
    saliency: ArrayLike,
    vertex_colors: ArrayLike | None = None,
    *,
    up: ArrayLike = (0.0, 0.0, 1.0),
    units: str | None = None,
    include_normals: bool = True,
) -> bytes:
    """A binary glTF 2.0 (GLB) of a mesh with its colours and saliency, upright and centred.

    Parameters
    ----------
    vertices : (n, 3) float
        The mesh (in the analysis, the simplification the saliency was computed on), in the
        scan's units.
    faces : (m, 3) int
        Its triangles, ``m >= 1``.
    saliency : (n,) float
        One finite value per vertex; written normalised to [0, 1] as ``_SALIENCY``.
    vertex_colors : (n, 3) or (n, 4) uint8, optional
        The scan's own sRGB colours (alpha ignored); plaster grey (:data:`PLASTER_RGB`)
        without them. Written as linear ``COLOR_0`` bytes (:func:`linear_bytes`).
    up : (3,) float, default +Z
        Which way is up in the scan (``UpAxis.vector``); it becomes glTF's +Y.
    units : str, optional
        The scan's length unit (a key of :data:`workers.geometry.units.MM_PER_UNIT`), only
        recorded in the extras: the coordinates are not scaled.
    include_normals : bool, default True
        Write per-vertex normals (smooth shading; without them glTF viewers draw facets).

    Returns
    -------
    bytes
        The GLB: one mesh, one node, one matte double-sided material, ``POSITION`` (float32,
        ``R @ v + t``), ``NORMAL``, ``COLOR_0`` and ``_SALIENCY``, uint32 indices, and
        ``scenes[0].extras`` as the module docstring lists. Deterministic.

    Raises
    ------
    ValueError
        If the mesh is malformed or has no faces, ``saliency`` is not ``n`` finite values,
        ``vertex_colors`` is not ``(n, 3)`` or ``(n, 4)``, ``up`` is not a direction, or
        ``units`` is not a known unit.

    References
    ----------
    .. [1] The Khronos Group, "glTF 2.0 Specification", 2021: §3.4 (Y-up, metres), §3.7.2.1
       (``POSITION``, ``NORMAL``, ``COLOR_0`` and underscore-prefixed application
       attributes), §3.9 (the default material), §4.4 (the GLB container).
    """
    v, f = checked_mesh(vertices, faces)
    values = np.asarray(saliency, dtype=np.float64).reshape(-1)
    if len(values) != len(v) or not np.isfinite(values).all():
        raise ValueError(f"saliency must be {len(v)} finite values; got {len(values)}")
    if units is not None and units not in MM_PER_UNIT:
        raise ValueError(f"units must be one of {', '.join(MM_PER_UNIT)}; got {units!r}")
    rotation = rotation_to_y_up(up)
    turned = v @ rotation.T
    translation = -(turned.min(axis=0) + turned.max(axis=0)) / 2.0
    positions = turned + translation
    low, high = float(values.min()), float(values.max())
    spread = high - low
    normalised = (values - low) / spread if spread > 0 else np.zeros_like(values)

    visual = trimesh.visual.TextureVisuals(
        material=PBRMaterial(
            name="scan",
            baseColorFactor=[255, 255, 255, 255],
            metallicFactor=0.0,
            roughnessFactor=0.9,
            doubleSided=True,
        )
    )
    visual.vertex_attributes["color"] = _rgba(vertex_colors, len(v))
    mesh = trimesh.Trimesh(
        vertices=positions,
        faces=f,
        vertex_normals=_vertex_normals(positions, f) if include_normals else None,
        visual=visual,
        vertex_attributes={SALIENCY_ATTRIBUTE: np.clip(normalised, 0.0, 1.0).astype(np.float32)},
        process=False,
        validate=False,
    )
    scene = trimesh.Scene()
    scene.add_geometry(mesh, geom_name="scan", node_name="scan")
    scene.metadata.update(
        {
            "format": FORMAT,
            "units": units,
            "metres_per_unit": MM_PER_UNIT[units] / 1000.0 if units else None,
            "scaled": False,
            "up": _rounded(np.asarray(up, dtype=np.float64).reshape(-1)),
            "rotation": _rounded(rotation),
            "translation": _rounded(translation),
            "centre": _rounded(-translation @ rotation),  # R is orthogonal: R^-1 = R^T
            "extent": _rounded(positions.max(axis=0) - positions.min(axis=0)),
            "saliency": {
                "attribute": SALIENCY_ATTRIBUTE,
                "min": low,
                "max": high,
                "normalised": "(saliency - min) / (max - min); 0 when max == min",
            },
            "colour_space": "COLOR_0 linear, converted from the scan's sRGB",
        }
    )
    return bytes(scene.export(file_type="glb", include_normals=include_normals))


def glb_json(glb: bytes) -> dict[str, Any]:
    """The JSON chunk of a GLB (glTF 2.0 §4.4: a 12-byte header, then the JSON chunk).

    Parameters
    ----------
    glb : bytes
        A binary glTF 2.0 file.

    Returns
    -------
    dict
        The parsed JSON chunk.

    Raises
    ------
    ValueError
        If the bytes are not a GLB version 2 beginning with a JSON chunk.

    References
    ----------
    .. [1] The Khronos Group, "glTF 2.0 Specification", 2021, §4.4 (GLB file format).
    """
    if len(glb) < 20:
        raise ValueError("not a GLB: shorter than its headers")
    magic, version, _ = struct.unpack_from("<4sII", glb, 0)
    length, kind = struct.unpack_from("<I4s", glb, 12)
    if magic != b"glTF" or version != 2 or kind != b"JSON":
        raise ValueError("not a glTF 2.0 binary file beginning with a JSON chunk")
    parsed: dict[str, Any] = json.load(io.BytesIO(glb[20 : 20 + length]))
    return parsed
