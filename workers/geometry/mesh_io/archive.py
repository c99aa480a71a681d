"""A zip of an OBJ with its MTL and texture images: how photogrammetry scans are shared.

The geometry is read by the project's own OBJ loader from the one ``.obj`` in the archive, so
its vertices are exactly the file's. The texture is baked into per-vertex colours for the
pictures: trimesh reads the OBJ again with its materials (``mtllib``, ``map_Kd``) from the
archive and samples each material's diffuse texture at the vertices' UVs
(``TextureVisuals.to_color``); each of our vertices takes the colour of trimesh's vertex at
the same position. A file the archive lacks (a missing MTL or image) leaves the scan without
colours, with a note saying which.

Bounds: at most :data:`MAX_MEMBERS` files and :data:`MAX_UNPACKED_BYTES` unpacked, checked on
the archive's directory before anything is read (a zip bomb is refused, not unpacked).
"""

from __future__ import annotations

import io
import posixpath
import zipfile
from collections.abc import Iterator
from typing import cast

import numpy as np

from workers.geometry.mesh_io.common import (
    LoadedMesh,
    MeshFormatError,
    _FileData,
    _reject_empty,
)
from workers.geometry.mesh_io.obj import _load_obj

__all__ = ["MAX_MEMBERS", "MAX_UNPACKED_BYTES"]

#: Files an archive may hold.
MAX_MEMBERS = 2_000
#: Unpacked bytes an archive may declare (the OBJ, its MTL and its images together).
MAX_UNPACKED_BYTES = 8 * 1024**3

_ZIP_MAGICS = (b"PK\x03\x04", b"PK\x05\x06")


def _sniff_zip(head: bytes, size: int) -> None:
    _reject_empty(size, "zip")
    if not head.startswith(_ZIP_MAGICS):
        raise MeshFormatError(
            "This is not a zip archive (it does not start with 'PK'). Upload a zip of an OBJ "
            "with its MTL and texture images, or the mesh file itself."
        )


def _members(archive: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    members = [
        info
        for info in archive.infolist()
        if not info.is_dir() and not info.filename.startswith("__MACOSX/")
    ]
    if len(members) > MAX_MEMBERS:
        raise MeshFormatError(
            f"The zip holds {len(members):,} files; at most {MAX_MEMBERS:,} are accepted "
            "(an OBJ, its MTL and its texture images)."
        )
    unpacked = sum(info.file_size for info in members)
    if unpacked > MAX_UNPACKED_BYTES:
        raise MeshFormatError(
            f"The zip unpacks to {unpacked / 1024**3:.1f} GiB; at most "
            f"{MAX_UNPACKED_BYTES / 1024**3:.0f} GiB are accepted."
        )
    return members


def _load_zip(data: _FileData) -> LoadedMesh:
    try:
        archive = zipfile.ZipFile(io.BytesIO(bytes(data)))
    except zipfile.BadZipFile as exc:
        raise MeshFormatError(f"This zip archive cannot be read: {exc}.") from None
    with archive:
        members = _members(archive)
        objs = [info for info in members if info.filename.lower().endswith(".obj")]
        if len(objs) != 1:
            found = ", ".join(info.filename for info in members[:10]) or "nothing"
            raise MeshFormatError(
                f"The zip must hold exactly one .obj file (with its .mtl and texture images); "
                f"it holds {len(objs)} among: {found}."
            )
        try:
            files = {info.filename: archive.read(info) for info in members}
        except (zipfile.BadZipFile, OSError, EOFError) as exc:
            raise MeshFormatError(f"A file in the zip cannot be unpacked: {exc}.") from None
    obj_name = objs[0].filename
    mesh = _load_obj(files[obj_name])
    colours, note = _baked_texture(files, obj_name, mesh.vertices)
    notes = [note for note in mesh.notes if not note.startswith("ignored materials")]
    notes.append(f"read {obj_name} from the zip; {note}")
    return mesh._replace(
        vertex_colors=colours if colours is not None else mesh.vertex_colors, notes=tuple(notes)
    )


def _baked_texture(
    files: dict[str, bytes], obj_name: str, vertices: np.ndarray
) -> tuple[np.ndarray | None, str]:
    """Per-vertex colours sampled from the OBJ's textures, and a note on what was done."""
    import trimesh  # heavy import, only needed here
    from scipy.spatial import cKDTree

    folder = posixpath.dirname(obj_name)
    lowered = {name.lower(): name for name in files}

    class ArchiveResolver(trimesh.resolvers.Resolver):
        def __init__(self) -> None:
            pass

        def get(self, name: str) -> bytes:
            path = posixpath.normpath(posixpath.join(folder, name.replace("\\", "/")))
            key = path if path in files else lowered.get(path.lower())
            if key is None:
                raise KeyError(name)  # trimesh then goes on without that file
            return files[key]

        def write(self, name: str, data: bytes) -> None:
            raise NotImplementedError

        def namespaced(self, namespace: str) -> ArchiveResolver:
            return self

        def keys(self) -> Iterator[str]:
            return iter(files)

    try:
        scene = trimesh.load_scene(
            io.BytesIO(files[obj_name]), file_type="obj", resolver=ArchiveResolver(),
            process=False,
        )  # fmt: skip
    except Exception as exc:  # a third-party parser: any failure only costs the colours
        return None, f"its materials could not be read ({type(exc).__name__}: {exc})"
    positions, colours = [], []
    for geometry in scene.geometry.values():
        if not isinstance(geometry, trimesh.Trimesh) or geometry.visual is None:
            continue
        if geometry.visual.kind != "texture":
            continue
        texture = cast("trimesh.visual.TextureVisuals", geometry.visual)
        if getattr(getattr(texture, "material", None), "image", None) is None:
            continue
        positions.append(np.asarray(geometry.vertices, dtype=np.float64))
        colours.append(np.asarray(texture.to_color().vertex_colors, dtype=np.uint8)[:, :4])
    if not positions:
        return None, "no texture image was found for it (no colours)"
    _, nearest = cKDTree(np.concatenate(positions)).query(vertices)
    baked = np.concatenate(colours)[nearest]
    return baked, "its texture was baked into vertex colours (sampled at the UVs), for pictures"
