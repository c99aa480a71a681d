"""glTF and GLB files: checked here (self-contained, no undecodable compression), parsed by
trimesh (``process=False``), and flattened into one mesh with node transforms applied."""

from __future__ import annotations

import base64
import io
import json
import struct
from collections.abc import Callable
from typing import TYPE_CHECKING, cast

import numpy as np

from workers.geometry.mesh_io.arrays import _check_polygon_indices, _finish
from workers.geometry.mesh_io.common import (
    _DISPLAY_NAMES,
    SNIFF_HEAD_BYTES,
    LoadedMesh,
    MeshFormatError,
    _FileData,
    _plural,
    _reject_empty,
    _reject_foreign_magic,
)

if TYPE_CHECKING:
    import trimesh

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

    # materials are read only when there are textures to bake into vertex colours
    textured = bool(tree.get("textures"))
    scene = trimesh.load_scene(
        io.BytesIO(data), file_type=fmt, process=False, skip_materials=not textured
    )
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
    any_colors = any(_visual_kind(g) in ("vertex", "texture") for _, _, g in instances)
    baked = 0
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
            elif _visual_kind(geometry) == "texture":
                # the base colour texture sampled at each vertex's UV (trimesh's to_color)
                texture = cast("trimesh.visual.TextureVisuals", geometry.visual)
                sampled = np.asarray(texture.to_color().vertex_colors, dtype=np.uint8)
                color_blocks.append(sampled.reshape(len(vertices), 4))
                baked += 1
            else:
                color_blocks.append(np.full((len(vertices), 4), 255, dtype=np.uint8))
    notes = [
        f"flattened {_plural(len(instances), 'glTF mesh instance')} into one mesh, applying "
        "node transforms (in node-name order; primitives kept separate, vertices not merged)"
    ]
    if mirrored:
        notes.append(f"reversed the triangle winding of {_plural(mirrored, 'mirrored instance')}")
    if any_colors and any(_visual_kind(g) not in ("vertex", "texture") for _, _, g in instances):
        notes.append("instances without vertex colours were given white")
    if baked:
        notes.append(
            f"baked the base colour texture of {_plural(baked, 'instance')} into vertex colours "
            "(sampled at each vertex's UV), for the pictures"
        )
    elif tree.get("materials") or tree.get("textures"):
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
