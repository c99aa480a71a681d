"""Automatic motif segmentation of a moulding scan (seed 000 §4.1).

A moulding's ornament repeats by a translation along one direction, and its motifs are
rectangular, so one motif is the slab of the scan between two parallel planes. Following the
paper, the planes are perpendicular to the line from an *anchor* vertex to its *match* in the
next motif and pass through both:

1. **Laplacian smoothing** of a simplified copy of the scan (umbrella operator).
2. **Micro-level edges**: mesh edges on one triangle, on more than two, or between two whose
   normals differ by more than π/6; their vertices are the edge points ``E``.
3. **Anchor** (Eq. 1): the vertex farthest from any edge point, ``argmax_m NN(E, p_m)``; or a
   vertex index or point the caller gives (the paper's manual path for complex motifs).
4. **Descriptor**: the Heat Kernel Signature at the smaller half of its time scales
   (:mod:`workers.geometry.heat_kernel`) plus the mesh saliency
   (:mod:`workers.geometry.saliency`) as one more dimension.
5. **Candidates**: the 6.5 % of vertices nearest the anchor in descriptor space (the paper
   says 5-8 %), kept if their distance to the anchor lies in ``[2.5 T_d, 6 T_d]`` and their
   own distance to the edges is at least ``0.75 d_m`` (``T_d = d_m``: the anchor's distance
   to its nearest edge point); a **RANSAC line** (100 iterations) through them drops the
   outliers; the **match** is the inlier nearest the anchor in descriptor space.
6. **Cut**: two planes perpendicular to anchor -> match, through each; the motif is the slab
   between them, cut from the full-resolution mesh.

What this module adds to the paper, and why (docs/segmentation.md has the measurements)
-------------------------------------------------------------------------------------
On the labelled generator set the paper's steps alone (Eq. 1's anchor, its best match, their
distance as the period) find the period within 2 % on 4 % of the scans: a profile's broad
flat faces and a mould's rims are as far from the edges as an egg's centre, but every point
along them looks alike, and the heat kernel is intrinsic, so it barely sees a relief on a
developable (swept) surface. So:

- **Several anchors.** The local maxima of Eq. 1's distance (non-maximum suppressed within
  their own distance) are tried in the paper's order, except that *ridges* (maxima whose
  neighbourhood of near-maximal distance is elongated, as along a flat strip parallel to the
  axis) come last.
- **The moulding's axis.** A swept profile has its normals perpendicular to the sweep, so
  the axis is the least-spread direction of the normals (:func:`extrusion_axis`). When the
  scan is swept enough to tell, RANSAC lines run along it (one candidate and the axis fix a
  line) and translations are measured along it; otherwise the paper's pair-sampled lines.
- **Several matches per anchor.** The best match and the next two inliers by descriptor
  distance (each at least ``T_d`` from the others) are hypotheses.
- **Self-registration.** Each hypothesis ``T`` is tested by translating the surface onto
  itself: a scan of its length (±20 %), a translation-only point-to-plane ICP, a search of
  the length that best verifies (±10 %), and a check of ``T / 2`` and ``T / 3`` (a match two
  or three motifs away). Only surface points whose normal has an axial component take part
  (a swept profile matches itself under any axial shift and would say nothing).
- **Verification and confidence.** The residual at ``T`` is compared with the residual of
  the same points at shifts of 1/4, 1/3, 1/2, 2/3 and 3/4 of ``T``, in bins a sixth of ``T``
  long along the axis; the median contrast over bins is the confidence that the surface
  repeats. A plain moulding, a sphere or a random surface scores near 0; the bins make a
  mould's non-periodic ends count for only their share of the length.
- **A wider window.** When no hypothesis verifies with the paper's ``[2.5, 6] T_d``, the
  anchors are tried again with ``[1.25, 10] T_d`` and with the harmonics of each match.

All analysis runs on simplifications (the paper: "all the steps ... can be operated on
simplified meshes"); only the final cut touches the full-resolution mesh.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from workers.geometry.heat_kernel import heat_kernel_signature
from workers.geometry.render import vertex_normals
from workers.geometry.saliency import mesh_saliency
from workers.geometry.simplify import simplify

__all__ = [
    "EdgeDetection",
    "MotifSegmentation",
    "SegmentationParams",
    "anchor_candidates",
    "detect_edges",
    "extrusion_axis",
    "laplacian_smooth",
    "motif_descriptors",
    "motif_preview",
    "segment_motif",
]

# residual shifts, as fractions of T, that a true repeat must register worse than T itself
_WRONG_SHIFTS = (0.25, 1 / 3, 0.5, 2 / 3, 0.75)
# a normal within 10 degrees of perpendicular to the axis says nothing about axial shifts
_INFORMATIVE_SINE = float(np.sin(np.radians(10.0)))


@dataclass(frozen=True)
class SegmentationParams:
    """Every setting of :func:`segment_motif`; defaults as measured in docs/segmentation.md.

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
        The moulding's axis (:func:`extrusion_axis`) guides RANSAC and the translations when
        its sweep ratio is below this; otherwise the paper's pair-sampled lines are used.
    min_confidence : float
        Below it the result is ``found=False``.
    stop_confidence : float
        A hypothesis this confident ends the search early.
    seed : int
        Seeds RANSAC and the registration samples; the result is deterministic.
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

    def __post_init__(self) -> None:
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
    """What :func:`segment_motif` found. Lengths are in the mesh's units.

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


class EdgeDetection(NamedTuple):
    """Micro-level edges (seed 000 §4.1): ``vertices`` marks every vertex of a detected edge
    (the edge points ``E``); the counts are of edges on one triangle (``border``), on more
    than two (``non_manifold``) and between two triangles at a dihedral angle above the
    threshold (``sharp``)."""

    vertices: np.ndarray
    border: int
    non_manifold: int
    sharp: int


# --------------------------------------------------------------------------- building blocks


def laplacian_smooth(
    vertices: np.ndarray, faces: np.ndarray, *, iterations: int = 5, step: float = 0.5
) -> np.ndarray:
    """Umbrella smoothing: each pass moves every vertex ``step`` of the way to the mean of
    its neighbours.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    iterations : int
        Passes (0 returns a copy).
    step : float
        In (0, 1].

    Returns
    -------
    (n, 3) float64
        Smoothed positions; isolated vertices stay where they are.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    n = len(v)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    adjacency = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    adjacency.data[:] = 1.0  # an edge shared by two faces counts once
    degree = np.asarray(adjacency.sum(axis=1)).ravel()
    mean_of_neighbours = sp.diags(1.0 / np.maximum(degree, 1.0)) @ adjacency
    moving = (degree > 0)[:, None]
    out = v.copy()
    for _ in range(iterations):
        out = out + step * np.where(moving, mean_of_neighbours @ out - out, 0.0)
    return out


def detect_edges(
    vertices: np.ndarray, faces: np.ndarray, *, angle: float = float(np.pi / 6)
) -> EdgeDetection:
    """Micro-level edge detection (seed 000 §4.1).

    An edge is detected when it is shared by one triangle, by more than two, or by two whose
    normals differ by more than ``angle``.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    angle : float
        Dihedral threshold in radians (angle between the two face normals).

    Returns
    -------
    EdgeDetection
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    sides = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(f)), 3)
    key = sides[:, 0] * len(v) + sides[:, 1]
    order = np.argsort(key, kind="stable")
    key, sides, owner = key[order], sides[order], owner[order]
    _, start, count = np.unique(key, return_index=True, return_counts=True)
    normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-300)
    pair = count == 2
    cosine = np.einsum("ij,ij->i", normals[owner[start[pair]]], normals[owner[start[pair] + 1]])
    sharp = np.zeros(len(start), dtype=bool)
    sharp[pair] = cosine < np.cos(angle)
    detected = sharp | (count == 1) | (count > 2)
    mask = np.zeros(len(v), dtype=bool)
    mask[sides[start[detected]].ravel()] = True
    return EdgeDetection(mask, int((count == 1).sum()), int((count > 2).sum()), int(sharp.sum()))


def anchor_candidates(
    positions: np.ndarray, edge_distance: np.ndarray, *, count: int = 8, elongation: float = 2.5
) -> tuple[np.ndarray, int]:
    """Local maxima of the distance to the edges (Eq. 1), best first, ridges last.

    Vertices are visited by decreasing distance ``D``; each taken maximum suppresses the
    vertices within ``D`` of it. A maximum is a *ridge* when the vertices near it (within
    ``D``) whose distance exceeds ``0.75 D`` spread more than ``elongation`` times further
    in one direction than in the next (a flat strip along the axis, where every point is as
    far from the edges and none can be matched); ridges are returned after the other maxima.

    Parameters
    ----------
    positions : (n, 3) float64
    edge_distance : (n,) float64
        ``NN(E, p_m)`` of Eq. 1.
    count : int
        How many maxima to return (fewer if the mesh has fewer).
    elongation : float
        Ratio of the first to the second principal spread above which a maximum is a ridge.

    Returns
    -------
    indices : (k,) int64
        ``k <= count``; ``indices[0]`` is Eq. 1's anchor unless it is a ridge.
    ridges : int
        How many ridge maxima were met while collecting them.
    """
    tree = cKDTree(positions)
    blocked = np.zeros(len(positions), dtype=bool)
    peaks: list[int] = []
    ridges: list[int] = []
    for index in np.argsort(-edge_distance, kind="stable"):
        if len(peaks) >= count:
            break
        if blocked[index]:
            continue
        radius = float(edge_distance[index])
        near = np.asarray(tree.query_ball_point(positions[index], radius), dtype=np.int64)
        blocked[near] = True
        blocked[index] = True
        plateau = positions[near[edge_distance[near] > 0.75 * radius]]
        spread = np.linalg.eigvalsh(np.cov(plateau.T)) if len(plateau) > 3 else np.ones(3)
        is_ridge = np.sqrt(spread[2] / max(spread[1], 1e-300)) > elongation
        (ridges if is_ridge else peaks).append(int(index))
    chosen = peaks + ridges[: max(0, count - len(peaks))]
    return np.asarray(chosen, dtype=np.int64), len(ridges)


def extrusion_axis(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, float]:
    """The direction a moulding is swept along, from its normals.

    A profile swept along an axis has every normal perpendicular to the axis, so the axis is
    the eigenvector of the smallest eigenvalue of the area-weighted normal covariance
    ``sum_f area_f n_f n_f^T``; the ornament tilts some normals but covers less area than
    the profile. Measured on the labelled set: median error 0.2°, worst 3.8°.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64

    Returns
    -------
    axis : (3,) float64
        Unit vector (its sign is arbitrary).
    sweep : float
        Smallest over middle eigenvalue, in [0, 1]: near 0 for a swept surface, near 1 when
        no direction is special (a sphere).
    """
    scaled = np.cross(
        vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]]
    )
    area = np.linalg.norm(scaled, axis=1)
    normals = scaled / np.maximum(area, 1e-300)[:, None]
    values, vectors = np.linalg.eigh((normals * area[:, None]).T @ normals)
    return vectors[:, 0], float(values[0] / max(values[1], 1e-300))


def motif_descriptors(
    vertices: np.ndarray,
    faces: np.ndarray,
    saliency: np.ndarray,
    *,
    descriptor_faces: int = 4_000,
    eigenpairs: int = 48,
    time_scales: int = 100,
    saliency_weight: float = 1.0,
) -> np.ndarray:
    """Per-vertex descriptor: the small-t Heat Kernel Signature plus saliency (seed 000 §4.1).

    The signature is computed on a simplification to ``descriptor_faces`` faces (its smallest
    time scale spreads over several of those triangles, so nothing is lost) and carried to
    every vertex from the nearest simplified vertex. Each time scale is ``log``-ed and
    standardised, the block divided by the root of its width (unit total variance); the log
    saliency, standardised, is appended times ``saliency_weight``.

    Parameters
    ----------
    vertices : (n, 3) float64
    faces : (m, 3) int64
    saliency : (n,) float64
        Non-negative saliency per vertex.
    descriptor_faces, eigenpairs, time_scales, saliency_weight
        As in :class:`SegmentationParams`.

    Returns
    -------
    (n, time_scales // 2 + 1) float64
    """
    coarse_v, coarse_f = (
        simplify(vertices, faces, target_faces=descriptor_faces)
        if len(faces) > descriptor_faces
        else (vertices, faces)
    )
    signature = np.log(
        heat_kernel_signature(coarse_v, coarse_f, eigenpairs=eigenpairs, times=time_scales)
    )
    if len(coarse_v) != len(vertices):
        _, nearest = cKDTree(coarse_v).query(vertices)
        signature = signature[nearest]
    block = _standardise(signature) / np.sqrt(signature.shape[1])
    salient = _standardise(np.log(np.maximum(saliency, 1e-12))[:, None])
    return np.column_stack([block, saliency_weight * salient])


def _standardise(x: np.ndarray) -> np.ndarray:
    spread = x.std(axis=0)
    return (x - x.mean(axis=0)) / np.where(spread > 0, spread, 1.0)


# --------------------------------------------------------------------------- self-registration

# surface points per translation: scanning and ICP, screening and checking a hypothesis, the
# final verdict
_SCAN_POINTS, _SCREEN_POINTS, _CHECK_POINTS, _FINAL_POINTS = 500, 800, 2_000, 6_000
# the share of residuals a length scan keeps (a mould's non-periodic ends are outliers)
_SCAN_TRIM = 0.7
# a hypothesis whose screening contrast is below this is not refined, nor more than
# _REFINED_PER_ANCHOR of an anchor's (the best by screening contrast)
_SCREEN_MIN, _REFINED_PER_ANCHOR = 0.1, 2
# verification bins are this fraction of the translation long and need this many points;
# at least _MIN_BINS must be filled (half a translation of overlap: 1.5 motifs in the scan)
_BIN_FRACTION, _BIN_POINTS, _MIN_BINS = 1 / 6, 10, 3
# a harmonic T / k replaces T when it verifies this well and its residual stays this close
_HARMONIC_CONTRAST, _HARMONIC_RESIDUAL = 0.3, 1.5
# weight of the normals against positions in the registration's nearest-neighbour search,
# in units of the residual cap
_NORMAL_WEIGHT = 1.0
# the length search after ICP: steps of the contrast scan, as fractions of the length
_LENGTH_STEPS = np.linspace(-0.1, 0.1, 5)


class Verification(NamedTuple):
    """How well the surface repeats under a translation (see :meth:`_Registration.verify`)."""

    contrast: float
    residual: float
    reference: float
    bins: int
    overlap: float


class _Registration:
    """The registration mesh translated onto itself: the KD-tree and normals are built once
    and queried for every hypothesis.

    Residuals are point-to-plane distances to the nearest vertex. ICP pairs points in
    position *and* orientation (a second tree holds ``(p, w n)``, ``w = _NORMAL_WEIGHT *
    cap``), so a block's side face slid onto the flat ground beside it is paired with the
    block's next side face, not the ground, and is pulled along the axis.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cap: float, seed: int) -> None:
        self.points = vertices
        self.normals = vertex_normals(vertices, faces)
        self.cap = cap
        self.tree = cKDTree(vertices)
        self.weight = _NORMAL_WEIGHT * cap
        self.oriented = cKDTree(np.hstack([vertices, self.weight * self.normals]))
        self.seed = seed

    def sample(self, direction: np.ndarray, budget: int) -> np.ndarray:
        """Up to ``budget`` vertex indices whose normal has an axial component."""
        index = np.flatnonzero(np.abs(self.normals @ direction) > _INFORMATIVE_SINE)
        if len(index) > budget:
            rng = np.random.default_rng(self.seed)
            index = np.sort(rng.choice(index, budget, replace=False))
        return index

    def overlap(self, index: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """The indices whose points stay within the surface's extent along the axis once
        translated."""
        length = float(np.linalg.norm(translation))
        axis = translation / length
        extent = self.points @ axis
        moved = self.points[index] @ axis + length
        return index[(moved > extent.min()) & (moved < extent.max())]

    def residuals(self, index: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """Point-to-plane distance of each translated point to the tangent plane of its
        nearest surface point, capped at ``cap`` (also where none is that close)."""
        distance, nearest = self.tree.query(
            self.points[index] + translation, distance_upper_bound=self.cap, workers=-1
        )
        out = np.full(len(index), self.cap)
        hit = np.isfinite(distance)
        target = nearest[hit]
        offset = self.points[index[hit]] + translation - self.points[target]
        across = np.abs(np.einsum("ij,ij->i", offset, self.normals[target]))
        out[hit] = np.minimum(across, self.cap)
        return out

    def trimmed_error(self, index: np.ndarray, translation: np.ndarray) -> float:
        """RMS of the best ``_SCAN_TRIM`` share of the residuals of the overlapping points."""
        inside = self.overlap(index, translation)
        if len(inside) < _BIN_POINTS * _MIN_BINS:
            return float("inf")
        squared = np.sort(self.residuals(inside, translation) ** 2)
        return float(np.sqrt(squared[: max(1, int(_SCAN_TRIM * len(squared)))].mean()))

    def scan(self, translation: np.ndarray, factors: np.ndarray) -> tuple[np.ndarray, float]:
        """The best of ``translation * factors`` by trimmed error, and its contrast on a
        small sample (:meth:`verify` with ``_SCREEN_POINTS``)."""
        index = self.sample(translation / np.linalg.norm(translation), _SCAN_POINTS)
        errors = [self.trimmed_error(index, translation * f) for f in factors]
        best = translation * factors[int(np.argmin(errors))]
        if not np.isfinite(min(errors)):
            return best, 0.0
        return best, self.verify(best, _SCREEN_POINTS).contrast

    def icp(self, translation: np.ndarray, max_change: float = 0.2) -> np.ndarray:
        """Translation-only point-to-plane ICP (correspondences found with the normals); the
        start is kept if ICP drifts further than ``max_change`` of its length (it has slid
        into another repeat or collapsed)."""
        length = float(np.linalg.norm(translation))
        index = self.sample(translation / length, _SCAN_POINTS)
        current = translation
        for _ in range(10):
            inside = self.overlap(index, current)
            query = np.hstack([self.points[inside] + current, self.weight * self.normals[inside]])
            distance, nearest = self.oriented.query(
                query, distance_upper_bound=self.cap, workers=-1
            )
            hit = np.isfinite(distance)
            target = nearest[hit]
            normals = self.normals[target]
            offset = self.points[inside[hit]] + current - self.points[target]
            r = np.einsum("ij,ij->i", offset, normals)
            if len(r) < 10:
                break
            step, *_ = np.linalg.lstsq(normals, -r, rcond=None)
            current = current + step
            if np.linalg.norm(current - translation) > max_change * length:
                return translation
            if np.linalg.norm(step) < 1e-4 * length:
                break
        return current

    def refine(self, translation: np.ndarray, max_change: float = 0.2) -> np.ndarray:
        """ICP, then the length that maximises the contrast within ±10 % (a parabola through
        the best of five steps), then ICP again. ICP alone stalls where translated points
        land on flat ground, which pulls nothing along the axis; the contrast does not."""
        translation = self.icp(translation, max_change)
        contrast = [
            self.verify(translation * (1 + s), _SCREEN_POINTS).contrast for s in _LENGTH_STEPS
        ]
        best = int(np.argmax(contrast))
        step = float(_LENGTH_STEPS[best])
        if 0 < best < len(_LENGTH_STEPS) - 1:
            low, mid, high = contrast[best - 1], contrast[best], contrast[best + 1]
            curvature = low - 2 * mid + high
            if curvature < 0:
                step += 0.5 * (low - high) / curvature * (_LENGTH_STEPS[1] - _LENGTH_STEPS[0])
        return self.icp(translation * (1 + step), max_change=0.05)

    def verify(self, translation: np.ndarray, budget: int) -> Verification:
        """The evidence that the surface repeats under ``translation``.

        The informative points whose translate stays on the surface's extent are binned by
        position along the axis (bins ``_BIN_FRACTION`` of the translation long); in each bin
        the RMS residual at ``T`` is compared with the median over the wrong shifts
        (:data:`_WRONG_SHIFTS` of ``T``) of the same points' RMS residual. ``contrast`` is
        the median over bins of ``1 - e(T) / e(wrong)``, clipped at 0; ``residual`` and
        ``reference`` the medians over bins of the two RMS values.
        """
        length = float(np.linalg.norm(translation))
        axis = translation / length
        index = self.sample(axis, budget)
        inside = self.overlap(index, translation)
        share = len(inside) / len(index) if len(index) else 0.0
        if len(inside) < _BIN_POINTS * _MIN_BINS:
            return Verification(0.0, float("inf"), float("inf"), 0, share)
        position = self.points[inside] @ axis
        bins = np.floor((position - position.min()) / (_BIN_FRACTION * length)).astype(np.int64)
        at_t = self.residuals(inside, translation) ** 2
        wrong = np.array([self.residuals(inside, f * translation) ** 2 for f in _WRONG_SHIFTS])
        contrasts, errors, references = [], [], []
        for b in np.unique(bins):
            member = bins == b
            if member.sum() < _BIN_POINTS:
                continue
            error = float(np.sqrt(at_t[member].mean()))
            reference = float(np.median(np.sqrt(wrong[:, member].mean(axis=1))))
            contrasts.append(1.0 - error / reference if reference > 0 else 0.0)
            errors.append(error)
            references.append(reference)
        if len(contrasts) < _MIN_BINS:
            return Verification(0.0, float("inf"), float("inf"), len(contrasts), share)
        return Verification(
            max(0.0, float(np.median(contrasts))),
            float(np.median(errors)),
            float(np.median(references)),
            len(contrasts),
            share,
        )


# --------------------------------------------------------------------------- the search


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
            if check.contrast > _HARMONIC_CONTRAST and (
                check.residual <= _HARMONIC_RESIDUAL * current.residual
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
    return best, tried


# --------------------------------------------------------------------------- entry point


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), not {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces must have shape (m, 3), not {f.shape}")
    if len(v) == 0 or len(f) == 0:
        raise ValueError("the mesh is empty: it needs vertices and faces")
    if not np.issubdtype(v.dtype, np.number) or not np.issubdtype(f.dtype, np.integer):
        raise ValueError("vertices must be numbers and faces integer vertex indices")
    v = np.asarray(v, dtype=np.float64)
    if not np.isfinite(v).all():
        raise ValueError("vertices contain NaN or infinite coordinates")
    f = np.asarray(f, dtype=np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"face indices must lie in [0, {len(v)}), not {f.min()} .. {f.max()}")
    return v, f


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
        small_saliency = mesh_saliency(smoothed, small_f)
    else:  # the caller's per-vertex saliency, from the input vertex nearest each one
        _, nearest = cKDTree(vertices).query(small_v)
        small_saliency = saliency[nearest]
    descriptors = motif_descriptors(
        smoothed, small_f, small_saliency, descriptor_faces=params.descriptor_faces,
        eigenpairs=params.eigenpairs, time_scales=params.time_scales,
        saliency_weight=params.saliency_weight,
    )  # fmt: skip
    timings["descriptors_s"] = time.perf_counter() - tick

    mean_edge = float(
        np.linalg.norm(small_v[small_f[:, 0]] - small_v[small_f[:, 1]], axis=1).mean()
    )
    registration = _Registration(fine_v, fine_f, 1.5 * mean_edge, params.seed)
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
        "registration_mesh": {"vertices": len(analysis.registration.points)},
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
        repetitions, motif_v, motif_f, timings, diagnostics,
    )  # fmt: skip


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


# --------------------------------------------------------------------------- preview

_SLAB_TINT = np.array([255.0, 168.0, 64.0])
_PLANE_COLOUR = np.array([210, 30, 30], dtype=np.uint8)
_REPEAT_COLOUR = np.array([60, 90, 200], dtype=np.uint8)


def motif_preview(
    result: MotifSegmentation,
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    size: int = 512,
    renderer: Any = None,
) -> bytes:
    """A PNG of the scan with the motif tinted and the two cutting planes drawn.

    The scan is seen from the side its surface faces (the mean vertex normal, made
    perpendicular to the axis), the axis horizontal. It is rendered once for shading and
    once for depth with the offscreen renderer (:mod:`workers.geometry.render`); each pixel's
    depth gives its 3D point, so the slab and the planes' traces on the surface are drawn
    exactly, at any mesh resolution: the motif tinted orange, the planes red, the other
    motif boundaries blue, the anchor and the match as green and blue dots, the message on
    top.

    Parameters
    ----------
    result : MotifSegmentation
        From :func:`segment_motif` on this mesh (a result with ``found=False`` shows the
        scan and the message only).
    vertices : (n, 3) float
    faces : (m, 3) int
    size : int
        Image side in pixels.
    renderer : workers.geometry.render.Renderer, optional
        Defaults to the process-wide one.

    Returns
    -------
    bytes
        PNG, ``size`` x ``size`` RGB.
    """
    from workers.geometry.pictures import png_bytes
    from workers.geometry.render import default_renderer
    from workers.geometry.views import Camera

    v, f = _check_mesh(vertices, faces)
    renderer = renderer or default_renderer()
    axis = result.axis if result.found else _main_direction(v)
    facing = vertex_normals(v, f).sum(axis=0)
    facing -= (facing @ axis) * axis
    if np.linalg.norm(facing) < 1e-9 * len(v):  # a closed or symmetric shape: any side
        facing = np.cross(axis, np.eye(3)[int(np.argmin(np.abs(axis)))])
    facing /= np.linalg.norm(facing)
    low, high = v.min(axis=0), v.max(axis=0)
    centre, reach = 0.5 * (low + high), float(np.linalg.norm(high - low))
    camera = Camera(
        eye=centre + 3.0 * reach * facing, target=centre, up=np.cross(axis, -facing),
        fov_degrees=30.0, near=0.1 * reach, far=10.0 * reach,
    ).framed(v, 0.04)  # fmt: skip
    view, projection = camera.view_matrix(), camera.projection_matrix()
    with renderer.upload(v, f) as mesh:
        shade = renderer.shaded(mesh, view, projection, size).astype(np.float64)
        depth = renderer.depth(mesh, view, projection, size, size).astype(np.float64)
    drawn = np.isfinite(depth)
    grey = np.where(drawn, 60.0 + 0.7 * shade, 255.0)
    image = np.repeat(grey[:, :, None], 3, axis=2)
    left, right, bottom, top = camera.image_window()
    if result.found and result.anchor_point is not None:
        x = left + (np.arange(size) + 0.5) / size * (right - left)
        y = top - (np.arange(size) + 0.5) / size * (top - bottom)
        z = np.where(drawn, depth, 0.0)
        in_view = np.stack([x[None, :] * z, y[:, None] * z, -z], axis=2)
        world = (in_view - view[:3, 3]) @ view[:3, :3]
        along = (world - result.anchor_point) @ result.axis
        footprint = (right - left) / size * z  # world size of a pixel at that depth
        slab = drawn & (along >= 0) & (along <= result.period)
        image[slab] = 0.65 * image[slab] + 0.35 * _SLAB_TINT
        for position in result.repetitions:
            plane = 0 <= position <= result.period * (1 + 1e-9)
            line = drawn & (np.abs(along - position) < (1.3 if plane else 0.6) * footprint)
            image[line] = _PLANE_COLOUR if plane else _REPEAT_COLOUR
        image = np.clip(image, 0, 255).astype(np.uint8)
        for point, colour in (
            (result.anchor_point, (30, 150, 60)),
            (result.match_point, (40, 90, 220)),
        ):
            _dot(
                image,
                _project(point, view, camera.image_window(), size),
                max(3, size // 120),
                colour,
            )
    return png_bytes(_caption(np.clip(image, 0, 255).astype(np.uint8), result.message))


def _main_direction(points: np.ndarray) -> np.ndarray:
    centred = points - points.mean(axis=0)
    return np.linalg.eigh(centred.T @ centred)[1][:, -1]


def _project(
    point: np.ndarray | None, view: np.ndarray, window: tuple[float, float, float, float], size: int
) -> tuple[float, float] | None:
    """(row, column) of a world point in the image, or None."""
    if point is None:
        return None
    q = view[:3, :3] @ point + view[:3, 3]
    if q[2] >= 0:
        return None
    left, right, bottom, top = window
    x, y = q[0] / -q[2], q[1] / -q[2]
    return (top - y) / (top - bottom) * size, (x - left) / (right - left) * size


def _dot(
    image: np.ndarray, at: tuple[float, float] | None, radius: int, colour: tuple[int, int, int]
) -> None:
    if at is None:
        return
    rows, cols = np.ogrid[: image.shape[0], : image.shape[1]]
    image[(rows - at[0]) ** 2 + (cols - at[1]) ** 2 <= radius**2] = colour


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw, ImageFont

    picture = Image.fromarray(image)
    draw = ImageDraw.Draw(picture)
    try:
        font: Any = ImageFont.load_default(size=max(10, image.shape[0] // 40))
    except TypeError:  # Pillow < 10.1: the fixed bitmap font
        font = ImageFont.load_default()
    draw.text((6, 4), text, fill=(0, 0, 0), font=font)
    return np.asarray(picture, dtype=np.uint8).copy()
