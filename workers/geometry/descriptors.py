"""Global shape descriptors the saliency paper compares against, each with its distance.

* :func:`d2_descriptor` / :func:`d2_distance`: the D2 shape distribution of Osada, Funkhouser,
  Chazelle & Dobkin ("Shape distributions", ACM TOG 21(4), 2002): the distribution of the
  distance between two random points of the surface.
* :func:`saliency_histogram` / :func:`saliency_histogram_distance`: the 1-D saliency
  descriptor of Rodriguez Echavarria & Song (2015): the distribution of per-vertex saliency
  over the surface.

Both descriptors are probability vectors (non-negative, summing to 1) so any histogram metric
applies; the distance each comes with is the one argued for below. ``docs/saliency.md``
records the choices and the measurements behind them.

D2 choices
----------
Sampling
    ``2 * pairs`` independent points, uniform on the surface: a triangle with probability
    proportional to its area, then a uniform point in it (the ``sqrt`` barycentric formula
    Osada et al. give). Each pair gives one distance, so the distances are i.i.d. samples of
    D2.
Pairs
    ``2**20`` (Osada's ``1024**2`` samples): the L1 distance between two samplings (seeds) of
    the same shape is then about 0.006 (64 bins), against 0.85 between a sphere and a
    10 x 1 x 1 box; about 0.4 s per descriptor.
Scale
    Distances are divided by their mean (Osada et al.'s "normalise by the mean"), so uniform scale
    does not change the descriptor: scaling multiplies every distance and the mean alike.
    With the same seed the same triangles and barycentric coordinates are drawn, so rigid
    motion and uniform scale change it only through floating-point rounding.
Bins
    64 bins over ``[0, max_ratio]`` with ``max_ratio = 3``: the longest distance is about 2.7
    mean distances for a 10 x 1 x 1 box, 3 for a segment, and two or less for compact shapes,
    so 3 holds the whole distribution of almost every surface; the rare distances beyond it
    (a long thin appendage on a compact body) are counted in the last bin, so nothing is lost
    and the vector still sums to 1. Osada histogrammed 1024 bins and fitted 64 linear pieces;
    64 plain bins are equivalent at this sample size.
Distance
    L1 between the two probability vectors. Osada et al. compared chi-squared, Bhattacharyya
    and Minkowski L_N norms of the PDFs and of the cumulative PDLs, and found L1 among the best
    (with little between the PDF and the PDL variant); it is also a metric, cheap, and needs no
    care with empty bins (chi-squared does). Range ``[0, 2]``.

Saliency histogram choices
--------------------------
What is histogrammed
    The saliency over its area-weighted mean (the normalisation D2 uses, for the same reason):
    ``s / mean(s)`` on ``[0, max_ratio]``, ``max_ratio = 3``, values beyond counted in the last
    bin. A constant factor on the saliency (its units, its overall level) cancels, and so does
    uniform scale of the mesh, as far as the saliency itself is scale invariant; what is left is
    how the surface is spread between plain (below the mean) and salient (above it), including
    the contrast between them. On the generator mouldings at most 0.3 % of the vertices lie
    beyond three times the mean. The alternative offered, ``log s`` mapped to ``[0, 1]`` by the
    mesh's own area-weighted 1st..99th percentiles, also cancels any change of contrast
    (``s -> c * s**g``), but that throws the contrast away, and on the measurement it did worse:
    all nine generator patterns at 10 k, 30 k and 90 k vertices, real saliency, EMD, the nearest
    histogram at another resolution was the same pattern for 25 of 54 queries with ``s / mean``
    (chance: 6) against 18 with the robust log range (20 against 15 with an earlier version of
    the saliency); the ratio of between-pattern to within-pattern distance was the same for
    both (1.8). Neither makes the saliency itself resolution independent: the
    stochastic-Laplacian saliency diffuses over a fixed number of edge hops, so it changes with
    the triangulation (``docs/saliency.md``).
Weights
    Each vertex counts with its one-third-ring area (a third of the area of every incident
    triangle; the barycentric dual cell, which unlike the Voronoi cell is positive on obtuse
    triangles too), so the histogram measures *surface area*, not vertex count: a region
    triangulated more finely does not count more, and resolution does not change it beyond
    what it changes in the saliency itself. Vertices no triangle uses have no area and do not
    count.
Bins
    32 over ``[0, 3]``: a scan has 10**4 to 10**6 vertices, so the bins in use are filled by
    hundreds of vertices or more; 16 and 64 bins measured the same.
Distance
    The earth mover's distance, which in 1-D is the L1 distance between the cumulative
    histograms, divided by the number of bins so it is a fraction of the histogram's axis
    (``[0, 1]``; times ``max_ratio`` it is in multiples of the mean saliency). Bins are
    ordered: a distribution that moves by one bin (re-meshing, noise, a slightly different
    profile) should be a little different, not as different as one that moves across the
    axis; chi-squared and L1 compare bins one by one and saturate as soon as two peaks stop
    overlapping. EMD is a metric.

Everything here is pure numpy and deterministic.
"""

from __future__ import annotations

import numpy as np

from workers.geometry.mesh_check import checked_mesh

__all__ = [
    "D2_BINS",
    "D2_MAX_RATIO",
    "D2_PAIRS",
    "SALIENCY_BINS",
    "SALIENCY_MAX_RATIO",
    "d2_descriptor",
    "d2_distance",
    "saliency_histogram",
    "saliency_histogram_distance",
    "vertex_areas",
]

#: Random point pairs per D2 descriptor (Osada's 1024**2).
D2_PAIRS = 1 << 20
#: Bins of the D2 histogram.
D2_BINS = 64
#: Upper end of the D2 histogram, in multiples of the mean distance.
D2_MAX_RATIO = 3.0
#: Bins of the saliency histogram.
SALIENCY_BINS = 32
#: Upper end of the saliency histogram, in multiples of the area-weighted mean saliency.
SALIENCY_MAX_RATIO = 3.0

# Pairs drawn per block: keeps temporaries near 50 MB whatever `pairs` is.
_PAIR_BLOCK = 1 << 18


def _check_mesh(vertices: object, faces: object) -> tuple[np.ndarray, np.ndarray]:
    return checked_mesh(vertices, faces)


def _face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a = vertices[faces[:, 0]]
    cross = np.cross(vertices[faces[:, 1]] - a, vertices[faces[:, 2]] - a)
    return 0.5 * np.sqrt(np.einsum("ij,ij->i", cross, cross))


def _check_count(value: object, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, not {value!r}")
    return int(value)


def vertex_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """One-third-ring (barycentric dual) area of every vertex.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
    faces : (m, 3) array_like of int

    Returns
    -------
    (n,) numpy.ndarray of float64
        A third of the summed area of the triangles using each vertex (a triangle listing a
        vertex twice counts twice for it); 0 for unreferenced vertices. Sums to the surface
        area.

    Raises
    ------
    ValueError
        For a malformed mesh (:func:`workers.geometry.mesh_check.checked_mesh`).

    References
    ----------
    .. [1] M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete Differential-Geometry
       Operators for Triangulated 2-Manifolds", Visualization and Mathematics III, 2003:
       the barycentric cell (a third of each incident triangle) beside the Voronoi cell.
    """
    v, f = _check_mesh(vertices, faces)
    third = _face_areas(v, f) / 3.0
    return np.bincount(f.ravel(), weights=np.repeat(third, 3), minlength=len(v))


def d2_descriptor(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    pairs: int = D2_PAIRS,
    bins: int = D2_BINS,
    max_ratio: float = D2_MAX_RATIO,
    seed: int = 0,
) -> np.ndarray:
    """The D2 shape distribution: distances between random surface points, over their mean.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        Vertex positions.
    faces : (m, 3) array_like of int
        Triangles; their total area must be positive.
    pairs : int, default D2_PAIRS (2**20)
        Random point pairs, i.e. distance samples; at least 2.
    bins : int, default D2_BINS (64)
        Histogram bins over ``[0, max_ratio]``.
    max_ratio : float, default D2_MAX_RATIO (3.0)
        Upper end of the histogram in multiples of the mean distance; distances beyond it
        are counted in the last bin.
    seed : int, default 0
        Seed of the random sampling (``numpy.random.default_rng``).

    Returns
    -------
    (bins,) numpy.ndarray of float64
        Probability of each bin (non-negative, sums to 1).

    Raises
    ------
    ValueError
        For malformed meshes, a mesh of zero area, ``pairs < 2``, ``bins < 1``,
        ``max_ratio <= 0``, or if every sampled distance is zero.

    Notes
    -----
    Invariant to rigid motion and uniform scale up to floating-point rounding for a fixed
    seed (the same triangles and barycentric coordinates are drawn); between seeds, two
    descriptors of one shape differ by sampling noise only (L1 about 0.006 at the defaults).

    References
    ----------
    .. [1] R. Osada, T. Funkhouser, B. Chazelle and D. Dobkin, "Shape Distributions",
       ACM Transactions on Graphics 21(4), 2002: the D2 shape function, the uniform surface sampling
       (``sqrt`` barycentric formula) and the normalisation by the mean distance.
    .. [2] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §6: D2-based retrieval is the baseline the saliency method is
       compared against.
    """
    v, f = _check_mesh(vertices, faces)
    n_pairs = _check_count(pairs, "pairs", 2)
    n_bins = _check_count(bins, "bins", 1)
    if not (np.isfinite(max_ratio) and max_ratio > 0):
        raise ValueError(f"max_ratio must be positive, not {max_ratio!r}")

    areas = _face_areas(v, f)
    total = float(areas.sum())
    if not total > 0:
        raise ValueError("the mesh has zero surface area: D2 is undefined")
    cumulative = np.cumsum(areas / total)
    cumulative[-1] = 1.0
    a, ab, ac = v[f[:, 0]], v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]

    rng = np.random.default_rng(seed)

    def points(count: int) -> np.ndarray:
        # Area-weighted triangle (side="right" never picks a zero-area face), uniform in it.
        face = np.searchsorted(cumulative, rng.random(count), side="right")
        np.minimum(face, len(f) - 1, out=face)
        r1 = np.sqrt(rng.random(count))
        r2 = rng.random(count)
        u = (r1 * (1.0 - r2))[:, None]
        w = (r1 * r2)[:, None]
        return np.asarray(a[face] + u * ab[face] + w * ac[face])

    distances = np.empty(n_pairs, dtype=np.float64)
    for start in range(0, n_pairs, _PAIR_BLOCK):
        stop = min(start + _PAIR_BLOCK, n_pairs)
        difference = points(stop - start) - points(stop - start)
        distances[start:stop] = np.sqrt(np.einsum("ij,ij->i", difference, difference))

    mean = float(distances.mean())
    if not mean > 0:
        raise ValueError("every sampled distance is zero: D2 is undefined")
    ratio = distances / mean
    index = np.minimum((ratio * (n_bins / max_ratio)).astype(np.int64), n_bins - 1)
    counts = np.bincount(index, minlength=n_bins).astype(np.float64)
    return np.asarray(counts / counts.sum())


def _check_pair(a: object, b: object) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    if x.ndim != 1 or y.ndim != 1:
        raise ValueError(f"descriptors must be one-dimensional, not {x.shape} and {y.shape}")
    if x.shape != y.shape:
        raise ValueError(f"descriptors differ in length: {len(x)} and {len(y)} bins")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("descriptors contain NaN or infinite entries")
    return x, y


def d2_distance(a: np.ndarray, b: np.ndarray) -> float:
    """L1 distance between two D2 descriptors (Osada et al. 2002, §5).

    Parameters
    ----------
    a, b : (bins,) array_like of float
        Descriptors from :func:`d2_descriptor` with the same ``bins``.

    Returns
    -------
    float
        ``sum(|a - b|)``: 0 for identical descriptors, at most 2 for probability vectors.
        Symmetric.

    Raises
    ------
    ValueError
        If the descriptors are not one-dimensional, differ in length, or are not finite.

    References
    ----------
    .. [1] R. Osada, T. Funkhouser, B. Chazelle and D. Dobkin, "Shape Distributions",
       ACM Transactions on Graphics 21(4), 2002: the L1 norm of the PDFs, among the best of the
       dissimilarity measures compared there.
    """
    x, y = _check_pair(a, b)
    return float(np.abs(x - y).sum())


def saliency_histogram(
    vertices: np.ndarray,
    faces: np.ndarray,
    saliency: np.ndarray,
    *,
    bins: int = SALIENCY_BINS,
    max_ratio: float = SALIENCY_MAX_RATIO,
) -> np.ndarray:
    """Area-weighted histogram of saliency over its area-weighted mean.

    Parameters
    ----------
    vertices : (n, 3) array_like of float
        Vertex positions.
    faces : (m, 3) array_like of int
        Triangles; their total area must be positive.
    saliency : (n,) array_like of float
        Per-vertex saliency, finite and non-negative (e.g.
        :func:`workers.geometry.saliency.mesh_saliency`).
    bins : int, default SALIENCY_BINS (32)
        Histogram bins over ``[0, max_ratio]``.
    max_ratio : float, default SALIENCY_MAX_RATIO (3.0)
        Upper end of the histogram in multiples of the mean; larger values are counted in the
        last bin.

    Returns
    -------
    (bins,) numpy.ndarray of float64
        Fraction of the surface area in each bin (non-negative, sums to 1): bin ``i`` holds the
        vertices with ``s / mean(s)`` in ``[i, i + 1) * max_ratio / bins``, each counted with
        its one-third-ring area (:func:`vertex_areas`); ``mean(s)`` is weighted alike. A
        saliency that is zero on the whole surface (a flat plate, for the diffusion reading)
        puts all of it in the first bin.

    Raises
    ------
    ValueError
        For a malformed mesh, a mesh of zero area, a saliency array of the wrong shape, with
        negative or non-finite values, ``bins < 1`` or ``max_ratio <= 0``.

    Notes
    -----
    Invariant to ``saliency -> c * saliency`` for ``c > 0`` (up to rounding), to rigid motion
    and uniform scale of the mesh (areas scale alike), and to the triangulation as far as the
    saliency itself is: vertices count with their area, not one each.

    References
    ----------
    .. [1] Rodriguez Echavarria & Song (2015), as cited
       in seed 001 §5.2 and §6: the histogram of saliency as a 1-D shape descriptor.
    .. [2] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1, Algorithm 1: the saliency histogrammed.
    """
    v, f = _check_mesh(vertices, faces)
    n_bins = _check_count(bins, "bins", 1)
    if not (np.isfinite(max_ratio) and max_ratio > 0):
        raise ValueError(f"max_ratio must be positive, not {max_ratio!r}")
    s = np.asarray(saliency)
    if s.ndim != 1 or len(s) != len(v):
        raise ValueError(f"saliency must have shape ({len(v)},), one per vertex, not {s.shape}")
    if not np.issubdtype(s.dtype, np.number) or np.iscomplexobj(s):
        raise ValueError(f"saliency must be real numbers, not {s.dtype}")
    s = s.astype(np.float64)
    if not np.isfinite(s).all() or (s < 0).any():
        raise ValueError("saliency must be finite and non-negative")

    weights = vertex_areas(v, f)
    total = float(weights.sum())
    if not total > 0:
        raise ValueError("the mesh has zero surface area: the histogram is undefined")
    mean = float(weights @ s) / total
    if not mean > 0:  # a flat plate: nothing stands out, all of it at the bottom
        return np.eye(n_bins)[0]
    used = weights > 0  # unreferenced vertices have no area and do not count
    ratio = s[used] / mean
    index = np.minimum((ratio * (n_bins / max_ratio)).astype(np.int64), n_bins - 1)
    histogram = np.bincount(index, weights=weights[used], minlength=n_bins)
    return np.asarray(histogram / histogram.sum())


def saliency_histogram_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Earth mover's distance between two saliency histograms (1-D: L1 of the CDFs).

    Parameters
    ----------
    a, b : (bins,) array_like of float
        Histograms from :func:`saliency_histogram` with the same ``bins``; non-negative with a
        positive sum (each is rescaled to sum 1).

    Returns
    -------
    float
        ``sum(|cumsum(a) - cumsum(b)|) / bins``: the mass that must move times how far, as a
        fraction of the histogram's axis. In ``[0, 1]``; 0 for identical histograms;
        symmetric.

    Raises
    ------
    ValueError
        If the histograms are not one-dimensional, differ in length, are not finite, have
        negative entries or sum to zero.

    References
    ----------
    .. [1] Y. Rubner, C. Tomasi and L. J. Guibas, "The Earth Mover's Distance as a Metric
       for Image Retrieval", International Journal of Computer Vision 40(2), 2000: the
       EMD, which for 1-D histograms with unit ground distance between neighbouring bins
       is the L1 distance between their cumulative histograms.
    .. [2] Rodriguez Echavarria & Song (2015), as cited
       in seed 001 §5.2 and §6: the saliency histogram compared.
    """
    x, y = _check_pair(a, b)
    if len(x) == 0:
        raise ValueError("histograms must have at least one bin")
    if (x < 0).any() or (y < 0).any():
        raise ValueError("histograms must be non-negative")
    sx, sy = x.sum(), y.sum()
    if not (sx > 0 and sy > 0):
        raise ValueError("histograms must have a positive sum")
    return float(np.abs(np.cumsum(x / sx) - np.cumsum(y / sy)).sum() / len(x))
