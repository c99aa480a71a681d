"""The analysis every upload gets: simplify -> saliency -> best view -> pictures and
descriptors (seed 001 §5). Pure: arrays in, arrays and bytes out; the task stores them.

Saliency and the best view run on a quadric simplification (the paper's Fig. 8: saliency is
insensitive to simplification), and the saliency is mapped back to every original vertex,
so the coloured mesh and the descriptors belong to the scan as uploaded. The saliency is the
diffusion reading (:mod:`workers.geometry.diffusion_saliency`): the literal reading does not
survive simplification (Fig. 8 Spearman 0.00), the diffusion reading does (median 0.94, worst
0.86; ``docs/saliency.md``), so what is served above 100 k faces follows the shape.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from workers.geometry.decimate import working_mesh
from workers.geometry.diffusion_saliency import STEPS
from workers.geometry.mesh_write import encode_ply
from workers.geometry.pictures import (
    colour_picture,
    png_bytes,
    saliency_colours,
    saliency_picture,
    thumbnail,
)
from workers.geometry.retrieval import flat_boundary_fraction, mould_probability
from workers.geometry.retrieval_methods import DESCRIPTORS, AnalysedMesh, compute_descriptors
from workers.geometry.saliency import DEFAULT_READING, mesh_saliency
from workers.geometry.simplify import map_to_vertices, simplify
from workers.geometry.up_axis import UpAxis, estimate_up_axis
from workers.geometry.views import BestView, best_view, render_best_view
from workers.geometry.web_copy import web_copy_glb

__all__ = ["MeshAnalysis", "analyse_mesh"]

Progress = Callable[[float, str], None]


class MeshAnalysis(NamedTuple):
    """What :func:`analyse_mesh` returns.

    saliency : (n,) float64, per original vertex; best : the best view (camera, scores);
    files : name -> (bytes, media type) to store; summary : JSON-ready figures and timings.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5 (Fig. 4): the saliency-guided analysis whose results these are.
    """

    saliency: np.ndarray
    best: BestView
    files: dict[str, tuple[bytes, str]]
    summary: dict[str, Any]


def _camera_json(best: BestView) -> dict[str, Any]:
    camera = best.camera._asdict()
    return {
        k: (np.asarray(v).tolist() if isinstance(v, np.ndarray) else v) for k, v in camera.items()
    }


def analyse_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    target_faces: int = 100_000,
    viewpoints: int = 300,
    view_size: int = 256,
    up: UpAxis | None = None,
    vertex_colors: np.ndarray | None = None,
    preview_size: int = 512,
    thumbnail_size: int = 256,
    whole_mesh_faces: int = 2_000_000,
    units: str | None = None,
    progress: Progress | None = None,
) -> MeshAnalysis:
    """Analyse one scan.

    Simplify to ``target_faces``, compute the saliency on the simplification and map it back
    to every vertex, choose the best view over ``viewpoints`` candidates, render the best
    view and the saliency picture of the full mesh, compute every registered descriptor and
    the flat-boundary fraction, encode the saliency-coloured PLY, and write the web copy
    (the simplification as a GLB with its colours and saliency).

    Parameters
    ----------
    vertices : (n, 3) float
        The scan as uploaded.
    faces : (m, 3) int
        Its triangles.
    target_faces : int
        Saliency and the best view run on a simplification to this many faces.
    viewpoints : int
        Candidate viewpoints for the best view (the paper uses 300).
    view_size : int
        Side of the best-view image in pixels.
    up : UpAxis, optional
        Which way is up (:func:`workers.geometry.up_axis.declared_up_axis`); the pictures are
        drawn with it pointing up. ``None``: estimated from the shape (of the simplified
        mesh: a welded surface of bounded size, where an STL's open base is still an edge).
    vertex_colors : (n, 3) or (n, 4) uint8, optional
        The scan's own colours, for the preview and the thumbnail (plaster without them).
    preview_size, thumbnail_size : int
        Sides of the colour preview and of the thumbnail made from it, pixels.
    whole_mesh_faces : int
        The working mesh (:mod:`workers.geometry.decimate`): duplicate corners welded, and
        above this many faces reduced by vertex clustering to about this many first. The
        pictures, descriptors and the coloured mesh are of the working mesh; the saliency is
        returned for every original vertex.
    units : str, optional
        The scan's length unit, recorded in the web copy's extras (nothing is scaled).
    progress : callable(fraction, message), optional
        Called with a fraction in [0, 1] and a message before each stage.

    Returns
    -------
    MeshAnalysis
        ``files`` holds ``best-view.png`` (grayscale, the similarity descriptor),
        ``saliency.png``, ``preview.png`` (colour), ``thumbnail.png`` (colour),
        ``saliency.ply`` (the working mesh with saliency colours), ``saliency.npy``
        (float32 per original vertex) and ``web.glb`` (the simplification for a browser
        viewer, :func:`workers.geometry.web_copy.web_copy_glb`: Y-up, centred, in the scan's
        units, its colours as ``COLOR_0`` and the saliency in [0, 1] as ``_SALIENCY``);
        ``summary`` the sizes, saliency range, best view, descriptors, flat-boundary fraction
        with its mould probability, the web copy's size, and per-stage timings.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1 (Algorithm 1, the saliency), §5.2 (the best view over 300
       candidate viewpoints, Eq. 6-8) and §6 (QSlim simplification before the analysis;
       the D2 and saliency-histogram baselines; moulds told by their flat boundary
       surfaces).
    .. [2] M. Garland and P. S. Heckbert, "Surface Simplification Using Quadric Error
       Metrics", SIGGRAPH 1997.
    """
    report = progress or (lambda fraction, message: None)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    timings: dict[str, float] = {}

    def timed(name: str, started: float) -> None:
        timings[name] = round(time.perf_counter() - started, 3)

    started = time.perf_counter()
    report(0.02, f"welding {len(vertices):,} vertices")
    working = working_mesh(vertices, faces, max_faces=whole_mesh_faces)
    work_v, work_f = working.vertices, working.faces
    colours = None
    if vertex_colors is not None:  # one colour per working vertex: the mean of its own
        count = np.maximum(np.bincount(working.inverse, minlength=len(work_v)), 1)
        given = np.asarray(vertex_colors, dtype=np.float64)[:, :3]
        colours = (
            np.stack(
                [np.bincount(working.inverse, given[:, c], len(work_v)) / count for c in range(3)],
                axis=1,
            )
            .round()
            .astype(np.uint8)
        )
    timed("working_mesh_s", started)

    started = time.perf_counter()
    report(0.1, f"simplifying {len(work_f):,} faces to {min(target_faces, len(work_f)):,}")
    small_vertices, small_faces = simplify(work_v, work_f, target_faces=target_faces)
    timed("simplify_s", started)

    started = time.perf_counter()
    report(0.25, f"saliency on {len(small_vertices):,} vertices")
    scales = STEPS  # reported as used
    small_saliency = mesh_saliency(
        small_vertices, small_faces, reading=DEFAULT_READING, scales=scales
    )
    work_saliency = (
        small_saliency
        if len(small_vertices) == len(work_v) and np.array_equal(small_vertices, work_v)
        else map_to_vertices(small_saliency, small_vertices, work_v)
    )
    saliency = work_saliency[working.inverse]
    timed("saliency_s", started)

    started = time.perf_counter()
    report(0.5, f"best view over {viewpoints} viewpoints")
    up = up or estimate_up_axis(small_vertices, small_faces)
    best = best_view(
        small_vertices, small_faces, small_saliency, viewpoints=viewpoints, up=up.vector
    )
    timed("best_view_s", started)

    started = time.perf_counter()
    report(0.7, "rendering the best view, the saliency picture and the preview")
    view = render_best_view(work_v, work_f, best.camera, size=view_size)
    picture = saliency_picture(work_v, work_f, best.camera, work_saliency, size=view_size)
    preview = colour_picture(work_v, work_f, best.camera, colours, size=preview_size)
    timed("pictures_s", started)

    started = time.perf_counter()
    report(0.85, "descriptors: " + ", ".join(DESCRIPTORS))
    descriptors = compute_descriptors(AnalysedMesh(work_v, work_f, work_saliency, view))
    flat_fraction = flat_boundary_fraction(small_vertices, small_faces)
    timed("descriptors_s", started)

    started = time.perf_counter()
    coloured = encode_ply(
        work_v, work_f, saliency_colours(work_saliency), comments=("saliency colours",)
    )
    timed("coloured_mesh_s", started)

    started = time.perf_counter()
    report(0.9, f"web copy of {len(small_faces):,} faces")
    small_colours = None
    if colours is not None:  # the nearest working vertex's colour
        small_colours = colours[_nearest(work_v, small_vertices)]
    web = web_copy_glb(
        small_vertices, small_faces, small_saliency, small_colours, up=up.vector, units=units
    )
    timed("web_copy_s", started)

    summary = {
        "vertices": len(vertices),
        "faces": len(faces),
        "working_mesh": {
            "method": working.method,
            "vertices": len(work_v),
            "faces": len(work_f),
            "cell": working.cell,
        },
        "simplified": {"vertices": len(small_vertices), "faces": len(small_faces)},
        "saliency": {
            "reading": DEFAULT_READING,
            "scales": scales,
            "threshold": 0.0,
            "min": float(saliency.min()) if len(saliency) else 0.0,
            "max": float(saliency.max()) if len(saliency) else 0.0,
            "mean": float(saliency.mean()) if len(saliency) else 0.0,
        },
        "up_axis": up._asdict(),
        "best_view": {
            "index": int(best.index),
            "viewpoints": viewpoints,
            "direction": np.asarray(best.direction).tolist(),
            "camera": _camera_json(best),
            "observed_saliency": float(best.observed_saliency[best.index]),
            "visibility": float(best.visibility[best.index]),
            "visible_vertices": int(best.raw_visible[best.index]),
            "image_size": view_size,
        },
        "descriptors": descriptors,
        "web_copy": {
            "bytes": len(web),
            "vertices": len(small_vertices),
            "faces": len(small_faces),
            "coloured": colours is not None,
        },
        "flat_boundary": {
            "fraction": flat_fraction,
            "mould_probability": mould_probability(flat_fraction),
        },
        "timings": timings,
    }
    files = {
        "best-view.png": (png_bytes(view), "image/png"),
        "saliency.png": (png_bytes(picture), "image/png"),
        "preview.png": (png_bytes(preview), "image/png"),
        "thumbnail.png": (png_bytes(thumbnail(preview, thumbnail_size)), "image/png"),
        "saliency.ply": (coloured, "application/x-ply"),
        "saliency.npy": (_npy(saliency.astype(np.float32)), "application/x-npy"),
        "web.glb": (web, "model/gltf-binary"),
    }
    return MeshAnalysis(saliency, best, files, summary)


def _nearest(points: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """The index of each query's nearest point (exact; the unbalanced tree builds faster)."""
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)
    index: np.ndarray = tree.query(queries, k=1)[1]
    return index


def _npy(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()
