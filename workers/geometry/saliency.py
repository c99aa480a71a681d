"""Mesh saliency by the stochastic Laplacian (seed 001 §5.1, Algorithm 1): two readings.

:func:`mesh_saliency` dispatches on ``reading`` (:data:`READINGS`):

- ``"diffusion"`` (the default): the loss of detail of the vertex matrix ``P`` under heat
  flow on the surface, the random walk of the paper's prose taken on the surface rather than
  on the mesh graph (:mod:`workers.geometry.diffusion_saliency`). It does not depend on the
  triangulation: Fig. 8 Spearman 0.95 median, 0.87 worst (``docs/saliency.md``).
- ``"displacement"``: the same loss of detail under the stochastic Laplacian's walk on the
  mesh graph (:mod:`workers.geometry.displacement_saliency`); Fig. 8 about 0.77.
- ``"literal"``: Algorithm 1 exactly as written, below, kept so every earlier figure stays
  reproducible. It compares transition matrices, which depend on the triangulation only.

The algorithm, literally
------------------------
For a mesh with vertices ``p_1 .. p_n`` and edge adjacency ``A`` (each undirected edge once):

1. ``W(i, j) = 1 / ||p_i - p_j||^2`` on edges, ``D_ii = sum_j W_ij``, ``L = D - W``.
2. ``L̂ = |L|`` elementwise, so ``L̂ = D + W``; the stochastic Laplacian ``𝓛 = [L̂]_r`` is
   ``L̂`` with every row normalised to sum 1.
3. ``F(1) = 𝓛``; for ``k = 2 .. K``: ``F(k) = [F(k-1) L̂]_r`` (multiplied by ``L̂``, *not*
   by ``𝓛``), then every entry below the precision ``λ`` is set to zero.
4. ``D(k) = sum_j |F(k)_ij - F(k-1)_ij|`` (row sums), and the saliency is
   ``𝓘 = sum_{k=2..K} D(k)``; ``log 𝓘`` is shown.

Readings of what the paper leaves open (see ``docs/saliency.md``)
-----------------------------------------------------------------
- **No renormalisation after thresholding.** The thresholded rows sum to a little less
  than one; the next step's row normalisation restores the sum, as in the algorithm.
  ``F(1)`` is not thresholded (the algorithm sets ``F(1) = 𝓛``).
- **"Below λ" is strict**: an entry equal to ``λ`` is kept, so ``λ = 0`` keeps everything.
- **Zero-length edges** (coincident vertices): the squared edge length is floored at
  ``(EDGE_FLOOR_FRACTION x median edge length)^2`` so ``W`` stays finite. The median is
  over the mesh's distinct edges; if it is zero, the median of the positive lengths is
  used; if every edge has length zero, every edge gets the same weight.
- **Duplicate faces and edges count once**; a face's side joining a vertex to itself
  (a face like ``(4, 4, 9)``) is not an edge.
- **Isolated and unreferenced vertices** have a zero row in ``L̂``; their saliency is 0
  and nothing is divided by zero. More generally a row that is entirely zero (also after
  thresholding, possible when ``λ`` is large) stays zero: normalising it gives zero.

Implementation
--------------
Rows of ``F`` evolve independently (row ``i`` is the distribution started at vertex
``i``), so a numba kernel propagates each row as a sparse vector: a dense scratch of
length ``n`` plus a list of touched indices per worker, ``L̂`` as CSR arrays. Workers
take blocks of ``block_rows`` rows in turn; memory is ``O(nnz(L̂) + threads x n)``. Every
row is computed by the same sequence of floating-point operations whatever the block size
and thread count, so those do not change the result by a single bit.
"""

from __future__ import annotations

import threading

import numba
import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from workers.geometry.diffusion_saliency import STEPS, diffusion_saliency
from workers.geometry.mesh_check import checked_faces, checked_vertices

__all__ = [
    "DEFAULT_BLOCK_ROWS",
    "DEFAULT_READING",
    "READINGS",
    "DEFAULT_SCALES",
    "DEFAULT_THRESHOLD",
    "EDGE_FLOOR_FRACTION",
    "difference_maps",
    "log_saliency",
    "mesh_saliency",
    "stochastic_laplacian",
]

#: The readings of Algorithm 1 :func:`mesh_saliency` knows (see the module notes).
READINGS: tuple[str, ...] = ("diffusion", "displacement", "literal")
#: The reading the analysis serves.
DEFAULT_READING: str = "diffusion"
#: Number of scales ``K`` of the literal reading (``F(1) .. F(K)``). See docs/saliency.md.
DEFAULT_SCALES: int = 5
#: Precision ``λ`` of the literal reading: entries of a normalised row below it are set to
#: zero. Chosen by measurement: see docs/saliency.md.
DEFAULT_THRESHOLD: float = 0.03
#: Rows per block handed to a worker in turn (granularity of the parallel split only).
DEFAULT_BLOCK_ROWS: int = 2048
# One kernel launch at a time: the kernel already uses every thread it is given, and numba's
# fallback "workqueue" threading layer aborts on concurrent launches from several threads.
KERNEL_LAUNCH = threading.Lock()
# numba's pool size (NUMBA_NUM_THREADS); `threads` beyond it are clipped
_MAX_THREADS: int = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))
#: Squared edge lengths are floored at ``(EDGE_FLOOR_FRACTION x median edge length)^2``.
EDGE_FLOOR_FRACTION: float = 1e-3


def _check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # no faces is allowed: every vertex is then isolated (saliency 0)
    v = checked_vertices(vertices)
    return v, checked_faces(faces, len(v), allow_empty=True)


@njit(cache=True)
def _build_lhat(
    vertices: np.ndarray, faces: np.ndarray, floor_fraction: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR arrays (indptr, indices, data) of ``L̂ = D + W``, columns sorted in each row.

    Sides ``(lo, hi)`` are bucketed by ``lo`` and deduplicated within the bucket, so the
    distinct edges come out sorted by ``(lo, hi)`` in O(m) work.
    """
    n = vertices.shape[0]
    m = faces.shape[0]
    count = np.zeros(n + 1, dtype=np.int64)
    for t in range(m):
        for c in range(3):
            a, b = faces[t, c], faces[t, (c + 1) % 3]
            if a != b:
                count[min(a, b) + 1] += 1
    bucket_ptr = np.cumsum(count)
    fill = bucket_ptr[:-1].copy()
    hi = np.empty(bucket_ptr[-1], dtype=np.int64)
    for t in range(m):
        for c in range(3):
            a, b = faces[t, c], faces[t, (c + 1) % 3]
            if a != b:
                lo = min(a, b)
                hi[fill[lo]] = max(a, b)
                fill[lo] += 1
    # sort each (small) bucket by insertion and drop repeats: distinct edges (lo < hi)
    upper = np.zeros(n, dtype=np.int64)  # distinct neighbours above each vertex
    edges_lo = np.empty(len(hi), dtype=np.int64)
    edges_hi = np.empty(len(hi), dtype=np.int64)
    n_edges = 0
    for lo in range(n):
        start, stop = bucket_ptr[lo], bucket_ptr[lo + 1]
        for p in range(start + 1, stop):
            key = hi[p]
            q = p - 1
            while q >= start and hi[q] > key:
                hi[q + 1] = hi[q]
                q -= 1
            hi[q + 1] = key
        for p in range(start, stop):
            if p == start or hi[p] != hi[p - 1]:
                edges_lo[n_edges] = lo
                edges_hi[n_edges] = hi[p]
                n_edges += 1
                upper[lo] += 1
    edges_lo = edges_lo[:n_edges]
    edges_hi = edges_hi[:n_edges]
    # weights 1 / max(|p_i - p_j|^2, floor), floor = (fraction x median length)^2
    d2 = np.empty(n_edges)
    for e in range(n_edges):
        s = 0.0
        for c in range(3):
            d = vertices[edges_lo[e], c] - vertices[edges_hi[e], c]
            s += d * d
        d2[e] = s
    w = np.ones(n_edges)
    if n_edges > 0:
        median = np.median(np.sqrt(d2))
        if median <= 0.0:
            positive = d2[d2 > 0.0]
            median = np.median(np.sqrt(positive)) if len(positive) > 0 else 0.0
        if median > 0.0:  # else every edge has length zero: all weights equal (1)
            floor = (floor_fraction * median) ** 2
            for e in range(n_edges):
                w[e] = 1.0 / max(d2[e], floor)
    # symmetric CSR: row i = [neighbours below i][diagonal][neighbours above i]
    lower = np.zeros(n, dtype=np.int64)
    degree = np.zeros(n)
    for e in range(n_edges):
        lower[edges_hi[e]] += 1
        degree[edges_lo[e]] += w[e]
        degree[edges_hi[e]] += w[e]
    indptr = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        size = lower[i] + upper[i]
        indptr[i + 1] = indptr[i] + size + (1 if size > 0 else 0)
    nnz = indptr[n]
    indices = np.empty(nnz, dtype=np.int64)
    data = np.empty(nnz)
    below = indptr[:-1].copy()
    above = np.empty(n, dtype=np.int64)
    for i in range(n):
        if lower[i] + upper[i] > 0:
            diagonal = indptr[i] + lower[i]
            indices[diagonal] = i
            data[diagonal] = degree[i]
            above[i] = diagonal + 1
    for e in range(n_edges):  # edges sorted by (lo, hi): both halves fill in column order
        a, b = edges_lo[e], edges_hi[e]
        indices[below[b]] = a
        data[below[b]] = w[e]
        below[b] += 1
        indices[above[a]] = b
        data[above[a]] = w[e]
        above[a] += 1
    return indptr, indices, data


def stochastic_laplacian(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """The absolute mesh Laplacian ``L̂ = |D - W| = D + W`` of seed 001 Eq. (3)-(5).

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangles as vertex indices in ``[0, n)``.

    Returns
    -------
    scipy.sparse.csr_matrix, (n, n) float64
        Symmetric, with ``W(i, j) = 1 / ||p_i - p_j||^2`` on each distinct edge (squared
        lengths floored at ``(EDGE_FLOOR_FRACTION x median edge length)^2``) and
        ``D_ii = sum_j W_ij`` on the diagonal. Rows of isolated or unreferenced vertices
        are empty. Indices are sorted within each row. The stochastic Laplacian ``𝓛`` is
        this matrix with its rows normalised to sum 1.

    Raises
    ------
    ValueError
        For arrays of the wrong shape or type, non-finite vertices or out-of-range indices.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1, Eq. (1)-(5): the mesh Laplacian ``L = D - W`` with inverse squared
       edge lengths as weights, ``L̂ = |L|`` and its row normalisation ``𝓛``.
    .. [2] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §4.2,
       Eq. (2)-(6): the same operator, used for the moulding enhancement.
    """
    v, f = _check_mesh(vertices, faces)
    n = len(v)
    indptr, indices, data = _build_lhat(v, f, EDGE_FLOOR_FRACTION)
    return sp.csr_matrix((data, indices, indptr), shape=(n, n))


def _check_parameters(scales: int, threshold: float, block_rows: int, threads: int | None) -> None:
    if isinstance(scales, bool) or not isinstance(scales, int | np.integer):
        raise ValueError(f"scales must be an integer, not {scales!r}")
    if scales < 2:
        raise ValueError(f"scales (K) must be at least 2, not {scales}")
    if isinstance(threshold, bool) or not isinstance(threshold, float | int | np.floating):
        raise ValueError(f"threshold must be a number, not {threshold!r}")
    if not (np.isfinite(threshold) and 0.0 <= threshold < 1.0):
        raise ValueError(f"threshold (λ) must lie in [0, 1), not {threshold}")
    if isinstance(block_rows, bool) or not isinstance(block_rows, int | np.integer):
        raise ValueError(f"block_rows must be an integer, not {block_rows!r}")
    if block_rows < 1:
        raise ValueError(f"block_rows must be at least 1, not {block_rows}")
    if threads is not None:
        if isinstance(threads, bool) or not isinstance(threads, int | np.integer):
            raise ValueError(f"threads must be an integer or None, not {threads!r}")
        if threads < 1:
            raise ValueError(f"threads must be at least 1, not {threads}")


@njit(cache=True, nogil=True)
def _saliency_rows(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    scales: int,
    threshold: float,
    block_rows: int,
    worker: int,
    workers: int,
    out: np.ndarray,
) -> None:
    """``D(k)`` of the rows in blocks ``worker, worker + workers, ...`` (one worker's share).

    ``out[i, k - 2]`` receives ``D(k)_i``; rows of isolated vertices are left untouched.
    """
    n = indptr.shape[0] - 1
    acc = np.zeros(n)  # F(k-1) L̂ for the current row, dense, zero outside `cur_idx`
    prev = np.zeros(n)  # F(k-1) for the current row, dense, zero outside `prev_idx`
    touched = np.zeros(n, dtype=np.int64)  # 1 where `acc` is in use (int: branch-free)
    cur_idx = np.empty(n + 1, dtype=np.int64)  # +1: branch-free appends write one past
    prev_idx = np.empty(n + 1, dtype=np.int64)
    cur_val = np.empty(n + 1)
    prev_val = np.empty(n + 1)  # F(k-1) compact, aligned with prev_idx
    n_blocks = (n + block_rows - 1) // block_rows
    for block in range(worker, n_blocks, workers):
        for i in range(block * block_rows, min(n, (block + 1) * block_rows)):
            rs = 0.0
            for p in range(indptr[i], indptr[i + 1]):
                rs += data[p]
            if rs <= 0.0:  # isolated or unreferenced vertex: empty row, saliency 0
                continue
            # F(1) = row i of the stochastic Laplacian (not thresholded)
            n_prev = 0
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                value = data[p] / rs
                prev[j] = value
                prev_idx[n_prev] = j
                prev_val[n_prev] = value
                n_prev += 1
            for k in range(2, scales + 1):
                # acc = F(k-1) L̂ (row i), its support appended to cur_idx, s = its sum.
                # Every j in F(k-1)'s support has its diagonal entry stored in L̂, so the
                # support of F(k-1) L̂ contains that of F(k-1): the loop below over cur_idx
                # sees every entry of |F(k) - F(k-1)|.
                n_cur = 0
                s = 0.0
                for a in range(n_prev):
                    j = prev_idx[a]
                    pj = prev_val[a]
                    for p in range(indptr[j], indptr[j + 1]):
                        col = indices[p]
                        x = pj * data[p]
                        cur_idx[n_cur] = col
                        n_cur += 1 - touched[col]
                        touched[col] = 1
                        acc[col] += x
                        s += x
                inv = 1.0 / s if s > 0.0 else 0.0
                # normalise, threshold (no renormalisation), difference; keep the survivors
                diff = 0.0
                n_keep = 0
                for c in range(n_cur):
                    col = cur_idx[c]
                    touched[col] = 0
                    value = acc[col] * inv
                    acc[col] = 0.0
                    value = value if value >= threshold else 0.0
                    diff += abs(value - prev[col])
                    cur_idx[n_keep] = col
                    cur_val[n_keep] = value
                    n_keep += value > 0.0
                out[i, k - 2] = diff
                # F(k) becomes F(k-1)
                for a in range(n_prev):
                    prev[prev_idx[a]] = 0.0
                if k < scales:
                    for c in range(n_keep):
                        prev[cur_idx[c]] = cur_val[c]
                    cur_idx, prev_idx = prev_idx, cur_idx
                    cur_val, prev_val = prev_val, cur_val
                    n_prev = n_keep


@njit(parallel=True, cache=True)
def _saliency_kernel(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    scales: int,
    threshold: float,
    block_rows: int,
    workers: int,
    out: np.ndarray,
) -> None:
    """One worker per thread; each owns a scratch of length n and takes blocks in turn."""
    for worker in prange(workers):
        _saliency_rows(indptr, indices, data, scales, threshold, block_rows, worker, workers, out)


def difference_maps(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    scales: int = DEFAULT_SCALES,
    threshold: float = DEFAULT_THRESHOLD,
    block_rows: int = DEFAULT_BLOCK_ROWS,
    threads: int | None = None,
) -> np.ndarray:
    """The difference maps ``D(2) .. D(K)`` of Algorithm 1, one column per scale.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions.
    faces : (m, 3) int
        Triangles as vertex indices in ``[0, n)``; ``m = 0`` is allowed (every vertex is
        then isolated).
    scales : int, default DEFAULT_SCALES
        ``K >= 2``.
    threshold : float, default DEFAULT_THRESHOLD
        The precision ``λ`` in ``[0, 1)``.
    block_rows : int, default DEFAULT_BLOCK_ROWS
        Rows per block handed to a worker in turn; does not change the result.
    threads : int, optional
        Worker threads, clipped to numba's ``NUMBA_NUM_THREADS``; ``None`` uses numba's
        current setting. Does not change the result.

    Returns
    -------
    (n, K - 1) float64
        Column ``k - 2`` holds ``D(k)_i = sum_j |F(k)_ij - F(k-1)_ij|``; rows of isolated
        and unreferenced vertices are zero. ``mesh_saliency`` is the row sum.

    Raises
    ------
    ValueError
        As :func:`mesh_saliency`.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1, Algorithm 1: ``F(k) = [F(k-1) L̂]_r``, entries below ``λ`` set to
       zero, and the difference map ``D(k)`` as the row sums of ``|F(k) - F(k-1)|``.
    """
    v, f = _check_mesh(vertices, faces)
    _check_parameters(scales, threshold, block_rows, threads)
    n = len(v)
    out = np.zeros((n, int(scales) - 1))
    indptr, indices, data = _build_lhat(v, f, EDGE_FLOOR_FRACTION)
    if n == 0 or len(data) == 0:
        return out
    with KERNEL_LAUNCH:
        previous = numba.get_num_threads()
        workers = previous if threads is None else min(int(threads), _MAX_THREADS)
        try:
            numba.set_num_threads(workers)
            _saliency_kernel(
                indptr, indices, data, int(scales), float(threshold), int(block_rows), workers,
                out,
            )  # fmt: skip
        finally:
            numba.set_num_threads(previous)
    return out


def mesh_saliency(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    reading: str = DEFAULT_READING,
    scales: int | None = None,
    threshold: float | None = None,
    block_rows: int = DEFAULT_BLOCK_ROWS,
    threads: int | None = None,
) -> np.ndarray:
    """Saliency ``𝓘`` of every vertex by the stochastic Laplacian (seed 001, Algorithm 1).

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions. The result is invariant to rigid motion and uniform scale.
    faces : (m, 3) int
        Triangles as vertex indices in ``[0, n)``; duplicates count once.
    reading : {"diffusion", "displacement", "literal"}, default DEFAULT_READING
        Which reading of Algorithm 1 (module notes).
    scales : int, optional
        ``K >= 2``. ``None``: :data:`DEFAULT_SCALES` for the literal reading,
        :data:`workers.geometry.diffusion_saliency.STEPS` for the diffusion reading, chosen
        from the surface for the displacement reading
        (:func:`workers.geometry.displacement_saliency.displacement_scales`).
    threshold : float, optional
        The precision ``λ`` in ``[0, 1)`` of the literal reading (``None``:
        :data:`DEFAULT_THRESHOLD`): after each step, entries of a normalised row strictly below
        it are set to zero (no renormalisation follows). The diffusion and displacement readings
        keep every entry; only ``None`` or 0 are accepted for them.
    block_rows : int, default DEFAULT_BLOCK_ROWS
        Literal reading: rows per block handed to a worker in turn; does not change the result.
    threads : int, optional
        Literal reading: worker threads (more than numba's ``NUMBA_NUM_THREADS`` are clipped
        to it). ``None`` uses numba's current setting. Does not change the result.

    Returns
    -------
    (n,) float64
        The raw saliency ``𝓘 >= 0`` (``0`` for isolated and unreferenced vertices). Use
        :func:`log_saliency` for display.

    Raises
    ------
    ValueError
        For an unknown reading, arrays of the wrong shape or type, non-finite vertices,
        out-of-range indices, ``scales < 2``, ``threshold`` outside ``[0, 1)`` (or non-zero for
        the diffusion and displacement readings), ``block_rows < 1`` or ``threads < 1``.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1, Algorithm 1: the saliency ``𝓘 = sum_{k=2..K} D(k)``, the first
       scale left out "to avoid being affected by noise perturbation".
    .. [2] Seed 000, "Restoration of Architectural Ornament for Historic Buildings", §4.1:
       the motif segmentation extends the HKS by "one extra dimension of saliency" (by
       the method of [SLMR14] there; the project uses this one).
    """
    if reading not in READINGS:
        raise ValueError(f"reading must be one of {', '.join(READINGS)}, not {reading!r}")
    if reading != "literal" and threshold not in (None, 0, 0.0):
        raise ValueError(f"the {reading} reading keeps every entry: threshold must be 0")
    if reading == "diffusion":
        return diffusion_saliency(vertices, faces, steps=STEPS if scales is None else scales)
    if reading == "displacement":
        # imported here: that module builds on this one's Laplacian
        from workers.geometry.displacement_saliency import displacement_saliency

        return displacement_saliency(vertices, faces, scales=scales)
    maps = difference_maps(
        vertices, faces, scales=DEFAULT_SCALES if scales is None else scales,
        threshold=DEFAULT_THRESHOLD if threshold is None else threshold,
        block_rows=block_rows, threads=threads,
    )  # fmt: skip
    return maps.sum(axis=1)


def log_saliency(saliency: np.ndarray) -> np.ndarray:
    """``log 𝓘`` for display, safe for zeros.

    Parameters
    ----------
    saliency : (n,) float
        Raw saliency from :func:`mesh_saliency` (non-negative, finite).

    Returns
    -------
    (n,) float64
        The natural logarithm. Zeros (isolated vertices) take the log of the smallest
        positive value present, so they sit at the bottom of the colour scale instead of
        at ``-inf``; if no value is positive the result is all zeros.

    Raises
    ------
    ValueError
        If the input is not one-dimensional, or holds negative or non-finite values.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1, Algorithm 1: the saliency map ``I = log(𝓘)``, "merely for a better
       visualisation effect".
    """
    s = np.asarray(saliency, dtype=np.float64)
    if s.ndim != 1:
        raise ValueError(f"saliency must have shape (n,), not {s.shape}")
    if not np.isfinite(s).all() or (s < 0).any():
        raise ValueError("saliency must be finite and non-negative")
    positive = s > 0
    if not positive.any():
        return np.zeros_like(s)
    return np.log(np.where(positive, s, s[positive].min()))
