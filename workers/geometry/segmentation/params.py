"""The settings (:class:`SegmentationParams`) and the result (:class:`MotifSegmentation`) of
:func:`~workers.geometry.segmentation.segment_motif`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class SegmentationParams:
    """Every setting of :func:`.segment_motif`; defaults as measured in docs/segmentation.md.

    Attributes
    ----------
    analysis_faces : int
        Faces of the simplification on which edges, anchors, descriptors and candidates
        are computed.
    registration_faces : int
        Faces of the (finer) simplification on which translations are refined and verified.
    descriptor_faces : int
        Faces of the (coarser) simplification whose Laplacian is eigen-decomposed for the
        heat kernel; the signature is carried to the analysis mesh by nearest vertex.
    smoothing_iterations, smoothing_step : int, float
        Umbrella (uniform Laplacian) smoothing before edge detection.
    edge_angle : float
        Dihedral threshold in radians (the paper: π/6).
    eigenpairs, time_scales : int
        Heat kernel eigenpairs and SOG09 time scales (the smaller half is used).
    saliency_weight : float
        Weight of the saliency dimension; the heat kernel block has unit total variance,
        so 1 gives saliency as much weight as the whole signature.
    candidate_fraction : float
        Share of the analysis vertices nearest the anchor in descriptor space.
    distance_window, fallback_window : (float, float)
        Candidate distances to the anchor in units of ``T_d``: the paper's window, then the
        wider second pass (``None``: no second pass).
    edge_ratio : float
        A candidate's distance to the edges must be at least this times the anchor's.
    ransac_iterations, ransac_tolerance : int, float
        RANSAC line fits and the inlier distance to the line, in units of ``T_d``.
    anchors : int
        Local maxima of Eq. 1 tried (automatic anchors).
    ridge_elongation : float
        A maximum whose near-maximal neighbourhood is more elongated than this is a ridge.
    matches_per_anchor : int
        Match hypotheses per anchor.
    max_sweep : float
        The moulding's axis (:func:`.extrusion_axis`) guides RANSAC and the translations when
        its sweep ratio is below this; otherwise the paper's pair-sampled lines are used.
    min_confidence : float
        Below it the result is ``found=False``.
    stop_confidence : float
        A hypothesis this confident ends the search early.
    seed : int
        Seeds RANSAC and the registration samples; the result is deterministic.
    surface_registration : bool
        Register points spread over the surface by area (``registration_points`` of them,
        each with its face's normal), with the residual cap set from the surface area, so
        the result does not depend on the triangulation; ``False``: the registration mesh's
        vertices and a cap from the analysis mesh's mean edge (before issue 18).
    registration_points : int
        Surface points of the registration (with ``surface_registration``).
    axial_candidates : bool
        When the paper's stages find nothing that verifies with ``stop_confidence``, scan
        shifts along the moulding's axis for more hypotheses (the result's ``path`` says
        which generator found the motif).
    cut_where_plain : bool
        With an automatic anchor, move the cut along the axis (within one period: the same
        repeat) to where the ornament is plainest, so the motif is cut between motifs, where
        a restorer would join printed pieces; ``False``: through the anchor (the paper).
    """

    analysis_faces: int = 10_000
    registration_faces: int = 40_000
    descriptor_faces: int = 4_000
    smoothing_iterations: int = 5
    smoothing_step: float = 0.5
    edge_angle: float = float(np.pi / 6)
    eigenpairs: int = 48
    time_scales: int = 100
    saliency_weight: float = 1.0
    candidate_fraction: float = 0.065
    distance_window: tuple[float, float] = (2.5, 6.0)
    fallback_window: tuple[float, float] | None = (1.25, 10.0)
    edge_ratio: float = 0.75
    ransac_iterations: int = 100
    ransac_tolerance: float = 0.25
    anchors: int = 8
    ridge_elongation: float = 2.5
    matches_per_anchor: int = 3
    max_sweep: float = 0.9
    min_confidence: float = 0.5
    stop_confidence: float = 0.6
    seed: int = 0
    surface_registration: bool = True
    registration_points: int = 30_000
    axial_candidates: bool = True
    cut_where_plain: bool = True

    def __post_init__(self) -> None:
        if self.registration_points < 1_000:
            raise ValueError(
                f"registration_points must be at least 1000, not {self.registration_points}"
            )
        for name in ("analysis_faces", "registration_faces", "descriptor_faces"):
            if getattr(self, name) < 100:
                raise ValueError(f"{name} must be at least 100, not {getattr(self, name)}")
        for name in ("eigenpairs", "anchors", "matches_per_anchor", "ransac_iterations"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be positive, not {getattr(self, name)}")
        if self.time_scales < 2:
            raise ValueError(f"time_scales must be at least 2, not {self.time_scales}")
        if not 0 < self.candidate_fraction <= 1:
            raise ValueError(
                f"candidate_fraction must lie in (0, 1], not {self.candidate_fraction}"
            )
        for window in (self.distance_window, self.fallback_window):
            if window is not None and not 0 <= window[0] < window[1]:
                raise ValueError(f"a distance window is (low, high) with 0 <= low < high: {window}")
        if not 0 <= self.min_confidence <= 1 or not 0 <= self.stop_confidence <= 1:
            raise ValueError("confidences lie in [0, 1]")


@dataclass(frozen=True)
class MotifSegmentation:
    """What :func:`.segment_motif` found. Lengths are in the mesh's units.

    Attributes
    ----------
    found : bool
        Whether a translational repeat was found with at least ``min_confidence``.
    confidence : float
        In [0, 1]: how well the surface repeats under ``translation`` (see the module notes).
    message : str
        One sentence for a person: what was found, or why nothing was.
    anchor_index, match_index : int or None
        Input vertices nearest the anchor and the match.
    anchor_point, match_point : (3,) float64 or None
        Where the two cutting planes pass: the anchor, and the anchor plus ``translation``
        (the refined match, not necessarily a vertex).
    translation : (3,) float64
        The repeat, anchor -> match (NaN when nothing was found).
    period : float
        ``|translation|`` (NaN when nothing was found).
    axis : (3,) float64
        ``translation / period``, the planes' common normal (NaN when nothing was found).
    planes : tuple of ((3,) point, (3,) unit normal)
        The two cutting planes (empty when nothing was found).
    repetitions : (r,) float64
        Every motif boundary inside the mesh, as positions along ``axis`` measured from
        ``anchor_point``: ``k * period`` for every integer ``k`` that falls within the mesh's
        extent along the axis (so 0 and ``period`` are the two planes).
    motif_vertices, motif_faces : (k, 3) float64, (t, 3) int64
        The slab between the planes, cut from the input mesh (an open surface; empty when
        nothing was found).
    timings : dict
        Seconds per stage and in total.
    diagnostics : dict
        Intermediate figures: mesh sizes, edge counts, every anchor tried with its candidate
        counts at each stage, and the verification of the chosen translation.
    path : str
        Which candidate generator proposed the motif (see the field's comment).
    """

    found: bool
    confidence: float
    message: str
    anchor_index: int | None
    anchor_point: np.ndarray | None
    match_index: int | None
    match_point: np.ndarray | None
    translation: np.ndarray
    period: float
    axis: np.ndarray
    planes: tuple[tuple[np.ndarray, np.ndarray], ...]
    repetitions: np.ndarray
    motif_vertices: np.ndarray
    motif_faces: np.ndarray
    timings: dict[str, float] = field(default_factory=dict)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    #: which candidate generator proposed the motif: "descriptor-ransac" (the paper's
    #: stages), "axial-shift" (the scan of shifts along the axis), "" when nothing was found
    path: str = ""
