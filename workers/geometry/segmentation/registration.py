"""Self-registration: the registration mesh translated onto itself, a hypothesis refined by
translation-only ICP and a length search, and the verification that the surface repeats."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from workers.geometry.render import vertex_normals

# residual shifts, as fractions of T, that a true repeat must register worse than T itself
_WRONG_SHIFTS = (0.25, 1 / 3, 0.5, 2 / 3, 0.75)
# a normal within 10 degrees of perpendicular to the axis says nothing about axial shifts
_INFORMATIVE_SINE = float(np.sin(np.radians(10.0)))
# surface points per translation: scanning and ICP, screening and checking a hypothesis, the
# final verdict
_SCAN_POINTS, _SCREEN_POINTS, _CHECK_POINTS, _FINAL_POINTS = 500, 800, 2_000, 6_000
# the share of residuals a length scan keeps (a mould's non-periodic ends are outliers)
_SCAN_TRIM = 0.7
# verification bins are this fraction of the translation long and need this many points;
# at least _MIN_BINS must be filled (half a translation of overlap: 1.5 motifs in the scan)
_BIN_FRACTION, _BIN_POINTS, _MIN_BINS = 1 / 6, 10, 3
# weight of the normals against positions in the registration's nearest-neighbour search,
# in units of the residual cap
_NORMAL_WEIGHT = 1.0
# surface-cloud normals are averaged over this many nearest points that turn less than this
# from them (measured on remeshed rope and dentil scans: periods off by 3-9 % with raw face
# normals, within 1.3 % with these)
_SMOOTHING_NEIGHBOURS, _SMOOTHING_ANGLE_DEG = 12, 30.0
# the length search after ICP: steps of the contrast scan, as fractions of the length
_LENGTH_STEPS = np.linspace(-0.1, 0.1, 5)


class Verification(NamedTuple):
    """How well the surface repeats under a translation (see :meth:`_Registration.verify`)."""

    contrast: float
    residual: float
    reference: float
    bins: int
    overlap: float


def surface_cloud(
    vertices: np.ndarray, faces: np.ndarray, count: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` points on the surface, area-weighted with stratified barycentric draws
    (deterministic for ``seed``), and the unit normal of the face each lies on. Faces with no
    area are never drawn."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    keep = area > 0
    if not keep.any():
        return np.zeros((0, 3)), np.zeros((0, 3))
    a, b, c, cross, area = a[keep], b[keep], c[keep], cross[keep], area[keep]
    rng = np.random.default_rng(seed)
    # stratified along the cumulative area: every face gets its share, no clumps
    cumulative = np.cumsum(area)
    targets = (np.arange(count) + rng.random(count)) / count * cumulative[-1]
    which = np.minimum(np.searchsorted(cumulative, targets), len(area) - 1)
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    points = a[which] + u[:, None] * (b[which] - a[which]) + v[:, None] * (c[which] - a[which])
    return points, cross[which] / area[which][:, None]


def smoothed_normals(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Each normal averaged with those of its nearest points that turn less than
    ``_SMOOTHING_ANGLE_DEG`` from it: a noisy scan's face normals are steadied as a vertex
    normal would be, while a CAD edge between faces stays sharp."""
    if len(points) <= _SMOOTHING_NEIGHBOURS:
        return normals
    _, near = cKDTree(points).query(points, k=_SMOOTHING_NEIGHBOURS)
    around = normals[near]
    alike = np.einsum("nkj,nj->nk", around, normals) > np.cos(np.radians(_SMOOTHING_ANGLE_DEG))
    summed = (around * alike[..., None]).sum(axis=1)
    return summed / np.linalg.norm(summed, axis=1, keepdims=True)


class _Registration:
    """The registration mesh translated onto itself: the KD-tree and normals are built once
    and queried for every hypothesis.

    Residuals are point-to-plane distances to the nearest vertex. ICP pairs points in
    position *and* orientation (a second tree holds ``(p, w n)``, ``w = _NORMAL_WEIGHT *
    cap``), so a block's side face slid onto the flat ground beside it is paired with the
    block's next side face, not the ground, and is pulled along the axis.
    """

    def __init__(self, points: np.ndarray, normals: np.ndarray, cap: float, seed: int) -> None:
        self.points = points
        self.normals = normals
        self.cap = cap
        self.tree = cKDTree(points)
        self.weight = _NORMAL_WEIGHT * cap
        self.oriented = cKDTree(np.hstack([points, self.weight * self.normals]))
        self.seed = seed

    @classmethod
    def of_vertices(
        cls, vertices: np.ndarray, faces: np.ndarray, cap: float, seed: int
    ) -> _Registration:
        """The mesh's vertices with their normals (the path before issue 18: as dense and
        even as the triangulation is)."""
        return cls(vertices, vertex_normals(vertices, faces), cap, seed)

    @classmethod
    def of_surface(
        cls, vertices: np.ndarray, faces: np.ndarray, count: int, cap: float, seed: int
    ) -> _Registration:
        """``count`` points spread over the surface by area, each with its face's normal, so
        the registration sees a CAD mesh's large flat faces as densely as a scan's relief."""
        points, normals = surface_cloud(vertices, faces, count, seed)
        return cls(points, smoothed_normals(points, normals), cap, seed)

    def sample(self, direction: np.ndarray, budget: int) -> np.ndarray:
        """Up to ``budget`` point indices whose normal has an axial component."""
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
