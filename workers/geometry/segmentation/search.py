"""The search for the repeat: the paper's candidate stages and RANSAC line for each anchor,
the match hypotheses, their harmonics, and the paper-only match kept for comparison."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from workers.geometry.segmentation.features import EdgeDetection
from workers.geometry.segmentation.params import SegmentationParams
from workers.geometry.segmentation.registration import (
    _CHECK_POINTS,
    _SCAN_POINTS,
    _SCREEN_POINTS,
    Verification,
    _Registration,
)

# a hypothesis whose screening contrast is below this is not refined, nor more than
# _REFINED_PER_ANCHOR of an anchor's (the best by screening contrast)
_SCREEN_MIN, _REFINED_PER_ANCHOR = 0.1, 2
# a harmonic T / k replaces T when it verifies this well and its residual stays this close
_HARMONIC_CONTRAST, _HARMONIC_RESIDUAL = 0.3, 1.5
# residuals below this share of the cap count as this much when harmonics are compared
_RESIDUAL_FLOOR = 0.03
# the axial-shift scan: lengths from 2 % to 67 % of the surface's extent along the axis (at
# least 1.5 motifs must overlap), in this many steps; its deepest minima become hypotheses
_AXIAL_RANGE, _AXIAL_STEPS, _AXIAL_HYPOTHESES = (0.02, 0.67), 400, 3


class _Analysis(NamedTuple):
    """The simplified meshes and the per-vertex fields the search works on."""

    registration: _Registration
    vertices: np.ndarray  # analysis mesh, as simplified
    smoothed: np.ndarray  # analysis mesh after Laplacian smoothing
    faces: np.ndarray
    edges: EdgeDetection
    edge_distance: np.ndarray  # Eq. 1's D
    descriptors: np.ndarray
    axis: np.ndarray | None  # the moulding's axis, if the scan is swept enough to tell


class _Candidate(NamedTuple):
    """One anchor -> match hypothesis, refined and verified."""

    anchor: int
    match: int
    translation: np.ndarray
    verification: Verification
    descriptor_agreement: float
    inlier_share: float
    window: tuple[float, float]
    harmonic: int
    #: which candidate generator proposed it: the paper's descriptor stages and RANSAC line
    #: ("descriptor-ransac") or the scan of shifts along the moulding's axis ("axial-shift")
    path: str = "descriptor-ransac"


def _matches(
    analysis: _Analysis,
    anchor: int,
    scale: float,
    window: tuple[float, float],
    params: SegmentationParams,
    rng: np.random.Generator,
    axis: np.ndarray | None,
) -> tuple[list[tuple[int, np.ndarray, float]], dict[str, Any]]:
    """The paper's candidate stages for one anchor: (match, translation, descriptor
    agreement) hypotheses, best first, and the candidate counts at each stage. With the
    moulding's ``axis``, RANSAC lines and translations run along it."""
    points, d = analysis.smoothed, analysis.edge_distance
    to_anchor = np.linalg.norm(analysis.descriptors - analysis.descriptors[anchor], axis=1)
    count = max(1, round(params.candidate_fraction * len(points)))
    nearest = np.argsort(to_anchor, kind="stable")[: count + 1]
    nearest = nearest[nearest != anchor][:count]
    distance = np.linalg.norm(points[nearest] - points[anchor], axis=1)
    in_window = nearest[(distance >= window[0] * scale) & (distance <= window[1] * scale)]
    far_from_edges = in_window[d[in_window] >= params.edge_ratio * d[anchor]]
    stages: dict[str, Any] = {
        "anchor": int(anchor),
        "edge_distance": float(d[anchor]),
        "window": list(window),
        "descriptor_nearest": len(nearest),
        "in_distance_window": len(in_window),
        "far_from_edges": len(far_from_edges),
        "ransac_inliers": 0,
    }
    if len(far_from_edges) == 0:
        return [], stages
    inliers = far_from_edges
    if len(far_from_edges) >= 3:
        tolerance = params.ransac_tolerance * scale
        keep = _ransac_line(points[far_from_edges], tolerance, params, rng, axis)
        inliers = far_from_edges[keep]
    stages["ransac_inliers"] = len(inliers)
    if axis is None:  # the line's direction seen from the anchor: steadier than one match
        offsets = points[inliers] - points[anchor]
        direction = np.linalg.eigh(offsets.T @ offsets)[1][:, -1]
    else:
        direction = axis
    typical = float(np.median(to_anchor)) or 1.0
    hypotheses: list[tuple[int, np.ndarray, float]] = []
    for match in inliers[np.argsort(to_anchor[inliers], kind="stable")]:
        if any(np.linalg.norm(points[match] - points[m]) <= scale for m, _, _ in hypotheses):
            continue  # the same neighbourhood as a better match
        along = float((analysis.vertices[match] - analysis.vertices[anchor]) @ direction)
        if abs(along) >= 0.5 * window[0] * scale:
            agreement = max(0.0, 1.0 - float(to_anchor[match]) / typical)
            hypotheses.append((int(match), along * direction, agreement))
        if len(hypotheses) >= params.matches_per_anchor:
            break
    stages["inlier_share"] = len(inliers) / len(far_from_edges)
    return hypotheses, stages


def _ransac_line(
    points: np.ndarray,
    tolerance: float,
    params: SegmentationParams,
    rng: np.random.Generator,
    axis: np.ndarray | None,
) -> np.ndarray:
    """Inlier mask of the line with the most of ``points`` within ``tolerance`` (RANSAC,
    ``params.ransac_iterations`` samples). A sample is a pair of points, as in the paper, or,
    when the moulding's ``axis`` is known, one point and the axis."""
    best = np.zeros(len(points), dtype=bool)
    for _ in range(params.ransac_iterations):
        if axis is None:
            i, j = rng.choice(len(points), 2, replace=False)
            direction = points[j] - points[i]
        else:
            i, direction = int(rng.integers(len(points))), axis
        norm = np.linalg.norm(direction)
        if norm == 0:
            continue
        offset = points - points[i]
        across = offset - np.outer(offset @ (direction / norm), direction / norm)
        inliers = np.linalg.norm(across, axis=1) < tolerance
        if inliers.sum() > best.sum():
            best = inliers
    return best


def _reduce_harmonics(
    registration: _Registration, translation: np.ndarray
) -> tuple[np.ndarray, int, Verification]:
    """Replace ``T`` by ``T / 2`` or ``T / 3`` while that repeats as well (the match lay two or
    three motifs away); returns the translation, its divisor and its verification."""
    current = registration.verify(translation, _CHECK_POINTS)
    divisor = 1
    reduced = True
    while reduced and current.contrast > _HARMONIC_CONTRAST:
        reduced = False
        for k in (2, 3):
            if registration.verify(translation / k, _SCREEN_POINTS).contrast < _SCREEN_MIN:
                continue
            shorter = registration.refine(translation / k, max_change=0.1)
            check = registration.verify(shorter, _CHECK_POINTS)
            # a floor under the residual: an exact model registers at T and T / 2 to rounding
            floor = _RESIDUAL_FLOOR * registration.cap
            if check.contrast > _HARMONIC_CONTRAST and (
                check.residual <= _HARMONIC_RESIDUAL * max(current.residual, floor)
            ):
                translation, current, divisor, reduced = shorter, check, divisor * k, True
                break
    return translation, divisor, current


def _search(
    analysis: _Analysis,
    anchors: np.ndarray,
    scales: np.ndarray,
    params: SegmentationParams,
) -> tuple[_Candidate | None, list[dict[str, Any]]]:
    """Try the anchors in order with the paper's window, then with the fallback window and
    the harmonics of each match, until a hypothesis verifies with ``stop_confidence``."""
    rng = np.random.default_rng(params.seed)
    registration = analysis.registration
    passes: list[tuple[tuple[float, float], tuple[int, ...]]] = [(params.distance_window, (1,))]
    if params.fallback_window is not None:
        passes.append((params.fallback_window, (1, 2, 3)))
    factors = np.linspace(0.8, 1.2, 9)
    best: _Candidate | None = None
    tried: list[dict[str, Any]] = []
    for window, harmonics in passes:
        for anchor, scale in zip(anchors, scales, strict=True):
            hypotheses, stages = _matches(
                analysis, int(anchor), float(scale), window, params, rng, analysis.axis
            )
            tried.append(stages)
            scored = []
            for match, translation, agreement in hypotheses:
                for k in harmonics:
                    scanned, screen = registration.scan(translation / k, factors)
                    scored.append((screen, match, scanned, agreement, k))
            scored.sort(key=lambda item: -item[0])
            for screen, match, translation, agreement, k in scored[:_REFINED_PER_ANCHOR]:
                if screen < _SCREEN_MIN:
                    continue
                refined, divisor, check = _reduce_harmonics(
                    registration, registration.refine(translation)
                )
                if best is None or check.contrast > best.verification.contrast:
                    best = _Candidate(
                        int(anchor), match, refined, check, agreement,
                        float(stages.get("inlier_share", 0.0)), window, k * divisor,
                    )  # fmt: skip
            if best is not None and best.verification.contrast >= params.stop_confidence:
                return best, tried
    if params.axial_candidates and analysis.axis is not None and len(anchors):
        best = _axial_search(analysis, int(anchors[0]), best, tried)
    return best, tried


def _axial_hypotheses(registration: _Registration, axis: np.ndarray) -> list[np.ndarray]:
    """Translations along the axis where the surface lands on itself better than at the
    lengths around: the deepest local minima of the trimmed registration error over a scan
    of lengths, deepest first. Needs no descriptor and no vertex near a match, so it works
    on any triangulation."""
    index = registration.sample(axis, _SCAN_POINTS)
    extent = float(np.ptp(registration.points @ axis))
    if len(index) == 0 or extent <= 0:
        return []
    lengths = extent * np.linspace(*_AXIAL_RANGE, _AXIAL_STEPS)
    errors = np.array([registration.trimmed_error(index, length * axis) for length in lengths])
    finite = np.isfinite(errors)
    if finite.sum() < 3:
        return []
    errors = np.where(finite, errors, errors[finite].max())
    reference = float(np.median(errors))
    minima = [
        i for i in range(1, len(errors) - 1)
        if errors[i] <= errors[i - 1] and errors[i] < errors[i + 1] and errors[i] < reference
    ]  # fmt: skip
    minima.sort(key=lambda i: errors[i])
    return [lengths[i] * axis for i in minima[:_AXIAL_HYPOTHESES]]


def _axial_search(
    analysis: _Analysis, anchor: int, best: _Candidate | None, tried: list[dict[str, Any]]
) -> _Candidate | None:
    """The axial-shift hypotheses, refined and verified like the paper's; the better of
    them and ``best``. The cut keeps the given anchor; the match is the analysis vertex
    nearest the anchor moved by the translation."""
    registration = analysis.registration
    assert analysis.axis is not None
    hypotheses = _axial_hypotheses(registration, analysis.axis)
    tried.append({"path": "axial-shift", "anchor": anchor, "hypotheses": len(hypotheses)})
    for translation in hypotheses:
        refined, divisor, check = _reduce_harmonics(registration, registration.refine(translation))
        if best is None or check.contrast > best.verification.contrast:
            target = analysis.vertices[anchor] + refined
            match = int(np.argmin(np.linalg.norm(analysis.vertices - target, axis=1)))
            best = _Candidate(
                anchor, match, refined, check, 0.0, 0.0, (0.0, 0.0), divisor, "axial-shift"
            )
    return best


def _paper_match(analysis: _Analysis, params: SegmentationParams) -> dict[str, Any] | None:
    """The paper's steps alone, for comparison: Eq. 1's anchor, its best match in the
    paper's window, and their distance as the period (no refinement, no verification)."""
    anchor = int(np.argmax(analysis.edge_distance))
    rng = np.random.default_rng(params.seed)
    hypotheses, _ = _matches(
        analysis, anchor, float(analysis.edge_distance[anchor]), params.distance_window, params,
        rng, None,
    )  # fmt: skip
    if not hypotheses:
        return None
    match = hypotheses[0][0]
    offset = analysis.vertices[match] - analysis.vertices[anchor]
    return {"anchor": anchor, "match": match, "period": float(np.linalg.norm(offset))}
