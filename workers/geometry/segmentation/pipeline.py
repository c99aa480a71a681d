"""The entry point :func:`segment_motif`: input checks, the simplified analysis, the search,
and the result with its cutting planes, repetitions and the motif cut from the input mesh."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from workers.geometry.mesh_check import checked_mesh
from workers.geometry.saliency import mesh_saliency
from workers.geometry.segmentation.features import (
    anchor_candidates,
    detect_edges,
    extrusion_axis,
    laplacian_smooth,
    motif_descriptors,
)
from workers.geometry.segmentation.params import MotifSegmentation, SegmentationParams
from workers.geometry.segmentation.registration import _FINAL_POINTS, _Registration
from workers.geometry.segmentation.search import _Analysis, _Candidate, _paper_match, _search
from workers.geometry.simplify import simplify


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return checked_mesh(vertices, faces)


def _check_anchor(anchor: object, vertices: np.ndarray) -> np.ndarray | None:
    """The anchor as a point (or None): a vertex index into ``vertices`` or a 3D point."""
    if anchor is None:
        return None
    if isinstance(anchor, (int, np.integer)) and not isinstance(anchor, bool):
        if not 0 <= int(anchor) < len(vertices):
            raise ValueError(f"anchor index {anchor} is out of range for {len(vertices)} vertices")
        return vertices[int(anchor)]
    point = np.asarray(anchor, dtype=np.float64) if not isinstance(anchor, bool) else None
    if point is None or point.shape != (3,):
        raise ValueError(f"anchor must be a vertex index or an (x, y, z) point, not {anchor!r}")
    if not np.isfinite(point).all():
        raise ValueError("the anchor point contains NaN or infinite coordinates")
    return point


#: Positions within one period where the cut may fall (see :func:`_plainest_cut`).
_PHASE_BINS, _PHASE_WINDOW = 64, 7


def _face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a = vertices[faces[:, 0]]
    return np.cross(vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a)


def _analyse(
    vertices: np.ndarray,
    faces: np.ndarray,
    saliency: np.ndarray | None,
    params: SegmentationParams,
    timings: dict[str, float],
) -> _Analysis:
    tick = time.perf_counter()
    fine_v, fine_f = simplify(vertices, faces, target_faces=params.registration_faces)
    small_v, small_f = simplify(fine_v, fine_f, target_faces=params.analysis_faces)
    timings["simplify_s"] = time.perf_counter() - tick

    tick = time.perf_counter()
    smoothed = laplacian_smooth(
        small_v, small_f, iterations=params.smoothing_iterations, step=params.smoothing_step
    )
    edges = detect_edges(smoothed, small_f, angle=params.edge_angle)
    if edges.vertices.any():
        edge_distance, _ = cKDTree(smoothed[edges.vertices]).query(smoothed)
    else:  # no edge anywhere: every vertex is as far from one as the mesh is wide
        edge_distance = np.full(len(smoothed), float(np.linalg.norm(np.ptp(smoothed, axis=0))))
    timings["edges_s"] = time.perf_counter() - tick

    tick = time.perf_counter()
    if saliency is None:
        # the literal reading the candidate filters were tuned with (docs/segmentation.md);
        # moving segmentation to the diffusion reading is measured with its own targets
        small_saliency = mesh_saliency(smoothed, small_f, reading="literal")
    else:  # the caller's per-vertex saliency, from the input vertex nearest each one
        _, nearest = cKDTree(vertices).query(small_v)
        small_saliency = saliency[nearest]
    descriptors = motif_descriptors(
        smoothed, small_f, small_saliency, descriptor_faces=params.descriptor_faces,
        eigenpairs=params.eigenpairs, time_scales=params.time_scales,
        saliency_weight=params.saliency_weight,
    )  # fmt: skip
    timings["descriptors_s"] = time.perf_counter() - tick

    if params.surface_registration:
        # the cap a mesh of analysis_faces equilateral triangles of this area would give
        area = float(np.linalg.norm(_face_cross(fine_v, fine_f), axis=1).sum() / 2)
        edge = np.sqrt(area / (np.sqrt(3) / 4 * params.analysis_faces))
        registration = _Registration.of_surface(
            fine_v, fine_f, params.registration_points, 1.5 * edge, params.seed
        )
    else:
        mean_edge = float(
            np.linalg.norm(small_v[small_f[:, 0]] - small_v[small_f[:, 1]], axis=1).mean()
        )
        registration = _Registration.of_vertices(fine_v, fine_f, 1.5 * mean_edge, params.seed)
    axis, sweep = extrusion_axis(fine_v, fine_f)
    return _Analysis(
        registration, small_v, smoothed, small_f, edges, edge_distance, descriptors,
        axis if sweep < params.max_sweep else None,
    )  # fmt: skip


def segment_motif(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    anchor: int | np.ndarray | tuple[float, float, float] | None = None,
    saliency: np.ndarray | None = None,
    params: SegmentationParams | None = None,
) -> MotifSegmentation:
    """Find one motif of a moulding scan and cut it out (seed 000 §4.1).

    Parameters
    ----------
    vertices : (n, 3) float
        The scan, any units, any pose; finite.
    faces : (m, 3) int
        Triangles, ``m >= 1``.
    anchor : int or (3,) float, optional
        The anchor: an index into ``vertices`` or a point near the surface (the paper's
        manual path for complex motifs). By default Eq. 1 and its runners-up.
    saliency : (n,) float, optional
        Saliency per input vertex (e.g. from the analysis pipeline); computed on the
        simplified mesh when omitted, which is cheaper than transferring it.
    params : SegmentationParams, optional
        Settings; the defaults are those measured in docs/segmentation.md.

    Returns
    -------
    MotifSegmentation
        With ``found=False``, ``NaN`` period and no cut when no translational repeat
        verifies with ``params.min_confidence`` (a bust, a plain moulding, a flower).

    Raises
    ------
    ValueError
        For an empty mesh, arrays of the wrong shape or type, NaN or infinite coordinates,
        out-of-range face indices, an anchor index out of range or an anchor that is not a
        finite (3,) point, or saliency of the wrong length.

    References
    ----------
    .. [1] "Restoration of Architectural Ornament for Historic Buildings", §4.1 (seed 000).
    .. [2] "Analysing the Decorative Style of 3D Heritage Collections based on Shape
       Saliency", §5.1, Algorithm 1 (seed 001): the saliency dimension.
    .. [3] Sun, Ovsjanikov & Guibas, "A Concise and Provably Informative Multi-Scale
       Signature Based on Heat Diffusion", Symposium on Geometry Processing (SGP), 2009.
    """
    started = time.perf_counter()
    params = params or SegmentationParams()
    v, f = _check_mesh(vertices, faces)
    anchor_point = _check_anchor(anchor, v)
    if saliency is not None:
        saliency = np.asarray(saliency, dtype=np.float64)
        if saliency.shape != (len(v),) or not np.isfinite(saliency).all() or (saliency < 0).any():
            raise ValueError(f"saliency must be ({len(v)},) finite and non-negative")
    timings: dict[str, float] = {}
    analysis = _analyse(v, f, saliency, params, timings)

    tick = time.perf_counter()
    automatic, ridges = anchor_candidates(
        analysis.smoothed, analysis.edge_distance, count=params.anchors,
        elongation=params.ridge_elongation,
    )  # fmt: skip
    d = analysis.edge_distance
    if anchor_point is None:
        anchors, scales = automatic, d[automatic]
    else:  # the given anchor; its window scale is at least that of a typical automatic one
        nearest = int(np.argmin(np.linalg.norm(analysis.vertices - anchor_point, axis=1)))
        anchors = np.array([nearest])
        scales = np.array([max(float(d[nearest]), float(np.median(d[automatic])))])
    best, tried = _search(analysis, anchors, scales, params)
    timings["search_s"] = time.perf_counter() - tick
    paper = _paper_match(analysis, params) if anchor_point is None else None

    diagnostics: dict[str, Any] = {
        "input": {"vertices": len(v), "faces": len(f)},
        "registration": {"points": len(analysis.registration.points)},
        "analysis_mesh": {"vertices": len(analysis.vertices), "faces": len(analysis.faces)},
        "edges": {
            "points": int(analysis.edges.vertices.sum()),
            "border": analysis.edges.border,
            "non_manifold": analysis.edges.non_manifold,
            "sharp": analysis.edges.sharp,
        },
        "ridge_maxima": ridges,
        "anchors_tried": tried,
        "paper_match": paper,
    }
    result = _assemble(v, f, analysis, best, anchor_point, params, diagnostics, timings)
    timings["total_s"] = time.perf_counter() - started
    return result


def _assemble(
    vertices: np.ndarray,
    faces: np.ndarray,
    analysis: _Analysis,
    best: _Candidate | None,
    given_anchor: np.ndarray | None,
    params: SegmentationParams,
    diagnostics: dict[str, Any],
    timings: dict[str, float],
) -> MotifSegmentation:
    """The result: final verification, planes, repetitions and the cut."""
    nothing = np.full(3, np.nan)
    if best is None:
        message = "no translational repetition found: no candidate match survived the filters"
        return MotifSegmentation(
            False, 0.0, message, None, None, None, None, nothing, float("nan"), nothing, (),
            np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), timings, diagnostics,
        )  # fmt: skip
    final = analysis.registration.verify(best.translation, _FINAL_POINTS)
    confidence = final.contrast
    diagnostics["chosen"] = {
        "anchor": best.anchor,
        "match": best.match,
        "window": list(best.window),
        "harmonic": best.harmonic,
        "path": best.path,
        "descriptor_agreement": best.descriptor_agreement,
        "inlier_share": best.inlier_share,
        "verification": final._asdict(),
        "translation": best.translation.tolist(),
    }
    anchor_point = analysis.vertices[best.anchor] if given_anchor is None else given_anchor
    anchor_index = int(np.argmin(np.linalg.norm(vertices - anchor_point, axis=1)))
    if confidence < params.min_confidence:
        message = f"no translational repetition found (confidence {confidence:.2f})"
        return MotifSegmentation(
            False, confidence, message, anchor_index, anchor_point, None, None, nothing,
            float("nan"), nothing, (), np.zeros(0), np.zeros((0, 3)),
            np.zeros((0, 3), dtype=np.int64), timings, diagnostics,
        )  # fmt: skip

    tick = time.perf_counter()
    period = float(np.linalg.norm(best.translation))
    axis = best.translation / period
    if given_anchor is None and params.cut_where_plain:
        anchor_point = _plainest_cut(analysis, anchor_point, axis, period)
    anchor_point = _inside(vertices, anchor_point, axis, period)
    anchor_index = int(np.argmin(np.linalg.norm(vertices - anchor_point, axis=1)))
    match_point = anchor_point + best.translation
    match_index = int(np.argmin(np.linalg.norm(vertices - match_point, axis=1)))
    along = (vertices - anchor_point) @ axis
    repetitions = period * np.arange(
        np.ceil(along.min() / period), np.floor(along.max() / period) + 1
    )
    motif_v, motif_f = _cut_slab(vertices, faces, along, anchor_point, axis, period)
    timings["cut_s"] = time.perf_counter() - tick
    message = f"motif found: period {period:.4g} mesh units, confidence {confidence:.2f}"
    return MotifSegmentation(
        True, confidence, message, anchor_index, anchor_point.copy(), match_index, match_point,
        best.translation.copy(), period, axis, ((anchor_point.copy(), axis), (match_point, axis)),
        repetitions, motif_v, motif_f, timings, diagnostics, best.path,
    )  # fmt: skip


def _plainest_cut(
    analysis: _Analysis, anchor: np.ndarray, axis: np.ndarray, period: float
) -> np.ndarray:
    """The anchor moved along the axis, within one period, to where the ornament is plainest:
    where the least surface faces along the axis (a swept profile faces across it, a motif's
    flanks along it), so the cut crosses the bare profile between motifs, not a motif."""
    points, normals = analysis.registration.points, analysis.registration.normals
    along = (points - anchor) @ axis
    # the scan's own ends face along the axis too, all at one phase: leave them out
    inner = (along > along.min() + period / 2) & (along < along.max() - period / 2)
    if inner.sum() < _PHASE_BINS:
        return anchor
    phase = np.mod(along[inner], period) / period
    weight = np.abs(normals[inner] @ axis)
    bins = np.bincount(
        np.minimum((phase * _PHASE_BINS).astype(np.int64), _PHASE_BINS - 1),
        weights=weight, minlength=_PHASE_BINS,
    )  # fmt: skip
    # summed over a window of a tenth of the period (circularly): the middle of the widest
    # plain stretch wins over the narrow inside of a bar, whose flanks lie just outside it
    half = _PHASE_WINDOW // 2
    smooth = sum(np.roll(bins, k) for k in range(-half, half + 1))
    best = int(np.argmin(smooth))
    return anchor + (best + 0.5) / _PHASE_BINS * period * axis


def _inside(
    vertices: np.ndarray, anchor: np.ndarray, axis: np.ndarray, period: float
) -> np.ndarray:
    """The anchor moved by whole periods (the same phase of the repeat) as little as needed
    for the slab ``[anchor, anchor + period]`` to lie within the mesh along the axis: an
    anchor at the far end of a scan would otherwise cut a slab past it."""
    along = (vertices - anchor) @ axis
    low, high = (
        int(np.ceil(along.min() / period - 1e-9)),
        int(np.floor(along.max() / period + 1e-9)) - 1,
    )
    if low > high or low <= 0 <= high:
        return anchor
    k = low if low > 0 else high
    return anchor + k * period * axis


def _cut_slab(
    vertices: np.ndarray,
    faces: np.ndarray,
    along: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    period: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The part of the mesh with ``0 <= along <= period``, triangles cut at both planes."""
    from trimesh.intersections import slice_faces_plane

    per_face = along[faces]
    touching = faces[(per_face.max(axis=1) >= 0) & (per_face.min(axis=1) <= period)]
    used, local = np.unique(touching, return_inverse=True)
    sub_v, sub_f = vertices[used], local.reshape(-1, 3)
    sub_v, sub_f = slice_faces_plane(sub_v, sub_f, plane_normal=axis, plane_origin=origin)[:2]
    sub_v, sub_f = slice_faces_plane(
        sub_v, sub_f, plane_normal=-axis, plane_origin=origin + period * axis
    )[:2]
    return np.asarray(sub_v, dtype=np.float64), np.asarray(sub_f, dtype=np.int64)
