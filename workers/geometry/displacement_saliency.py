"""Saliency as the loss of detail of the vertex matrix: the *displacement* reading of seed 001 §5.1.

Algorithm 1 of seed 001 takes "a mesh M represented by a vertex matrix P and a face matrix T",
yet, read literally (:mod:`workers.geometry.saliency`), it never uses P: the difference maps
compare transition matrices, which depend on edge lengths and valences only. The literal
reading therefore paints the triangulation (``docs/saliency.md``: Spearman 0.00 between a mesh
and its 10 % simplification). This module is the reading the paper's prose describes, sentence
by sentence:

- "the row based normalisation ... guarantees that **the vertex matrix is updated by a
  stochastic matrix in each iteration**, which in fact describes the transitions of a Markov
  chain": ``P(k) = 𝓛 P(k-1)``, ``P(1) = 𝓛 P``, with ``𝓛 = [L̂]_r`` the stochastic Laplacian of
  Eq. (5) and ``L̂`` built from the weights ``1 / ||p_i - p_j||^2`` of Eq. (3).
- "the k-th stochastic Laplacian produced through a series of k-1 matrix multiplications gives
  **the k-step transition probability**": ``F(k) = 𝓛^k`` and ``P(k) = F(k) P``, so row ``i``
  of ``F(k)`` is exactly the walk's distribution over the k-ring of vertex ``i``.
- "only the transitions within a neighbourhood is available ... the k-step transition actually
  defines **a connected k-ring neighbourhood**": with the precision ``λ = 0`` a row of ``F(k)``
  keeps its whole k-ring, so the neighbourhoods really grow with ``k`` (the literal default
  ``λ = 0.03`` keeps a median of 8 entries a row at every k: the hierarchy is switched off).
  ``λ`` is therefore fixed at 0 here: nothing is truncated, and ``P(k)`` is computed by ``k``
  sparse products of ``𝓛`` with an (n, 4) matrix, never forming ``F(k)``.
- "we essentially perform **a displacement in a k-ring neighbourhood for each vertex**. Such a
  vertex displacement leads to **the loss of local surface details** and a hierarchy of meshes
  with multiple scales of details is formed. **The more salient the vertices, the more the loss
  of corresponding local details**": the difference map is the displacement between two
  consecutive meshes of that hierarchy, ``D(k)_i = |n_i · (P(k)_i - P(k-1)_i)|``.
- "the aggregation of the difference maps at all scales **excluding the first one** in order to
  avoid being affected by noise perturbation": ``𝓘 = sum_{k=2..K} D(k)``.

Three choices the paper does not make, each measured (``bench/bench_fig8.py``; figures in
``docs/saliency.md``):

- **Only the normal component** of the displacement. With weights ``1/|e|^2`` the walk drifts
  tangentially towards short edges (a known property of umbrella smoothing, Desbrun et al.
  1999); that drift is the triangulation again. Projected on the vertex normal, a flat sheet
  has no displacement at all, whatever its triangulation.
- **Per unit of spread**: ``𝓘_i`` is divided by the variance of row ``i`` of ``F(K)``, the
  squared radius of the patch the walk covered (lengths in units of the vertices' RMS distance
  from their centroid, so it is unitless).
  The normal displacement of a walk of spread ``σ`` on a surface of mean curvature ``H`` is about
  ``σ² H``, so the quotient reads as curvature at the scale of the patch: it no longer grows
  where the triangles are large.
- **K from the surface, not a constant**: a walk of ``K`` steps spreads over about ``K h²`` of
  surface (``h`` the root-mean-square edge length), so ``K = AREA_FRACTION x area / h²``
  (at least 2, at most :data:`MAX_SCALES`) makes a mesh and its 10 % simplification look at
  the same patches, instead of at ten times larger ones on the coarse mesh. A stopping rule on
  the measured spread (the median patch radius reaching a fraction of ``sqrt(area)``) was
  tried and scored lower on Fig. 8 (median 0.70 against 0.73, worst 0.45 against 0.45).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit, prange

from workers.geometry.saliency import KERNEL_LAUNCH, stochastic_laplacian
from workers.geometry.surface_measures import surface_measures, unit_mesh

__all__ = [
    "MAX_SCALES",
    "AREA_FRACTION",
    "displacement_saliency",
    "displacement_scales",
    "stochastic_matrix",
]

#: ``K = AREA_FRACTION x area / (rms edge length)²``: chosen on Fig. 8 (30 k-vertex meshes;
#: 0.002, 0.004, 0.008 gave medians 0.73, 0.70, 0.67 at 30 k vertices).
AREA_FRACTION: float = 0.002
#: Upper bound on K (cost is linear in K: about 17 ms a step at 1.1 M vertices on 2 cores).
#: Not reached by the analysis's <= 100 k-face meshes (K = 14 .. 93 on the Fig. 8 meshes);
#: above about 150 k vertices the patches are then smaller than AREA_FRACTION of the surface.
MAX_SCALES: int = 100


def stochastic_matrix(vertices: np.ndarray, faces: np.ndarray) -> sp.csr_matrix:
    """The stochastic Laplacian ``𝓛 = [L̂]_r`` of seed 001 Eq. (5) (rows sum to 1, or 0).

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int

    Returns
    -------
    scipy.sparse.csr_matrix, (n, n) float64
        ``L̂ = D + W`` of :func:`workers.geometry.saliency.stochastic_laplacian` with every
        non-empty row divided by its sum; rows of isolated vertices stay empty.
    """
    walk = stochastic_laplacian(vertices, faces)
    rows = np.repeat(np.arange(walk.shape[0]), np.diff(walk.indptr))
    sums = np.bincount(rows, weights=walk.data, minlength=walk.shape[0])
    walk.data /= sums[rows]  # every stored row has a positive diagonal: no zero sums
    return walk


@njit(parallel=True, cache=True)
def _walk_step(
    indptr: np.ndarray,
    indices: np.ndarray,
    data: np.ndarray,
    state: np.ndarray,
    following: np.ndarray,
    normals: np.ndarray,
    total: np.ndarray,
) -> None:
    """``following = 𝓛 state`` (n x 4) and ``total += |n · (following - state)[:, :3]|``.

    One pass over the rows in parallel (scipy's product is single-threaded, and would need a
    second pass for the difference).
    """
    for i in prange(state.shape[0]):
        a0 = a1 = a2 = a3 = 0.0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            w = data[p]
            a0 += w * state[j, 0]
            a1 += w * state[j, 1]
            a2 += w * state[j, 2]
            a3 += w * state[j, 3]
        following[i, 0], following[i, 1], following[i, 2], following[i, 3] = a0, a1, a2, a3
        total[i] += abs(
            (a0 - state[i, 0]) * normals[i, 0]
            + (a1 - state[i, 1]) * normals[i, 1]
            + (a2 - state[i, 2]) * normals[i, 2]
        )


def _scales_for(area: float, squared: float, max_scales: int) -> int:
    if squared <= 0.0:
        return 2
    return int(np.clip(round(AREA_FRACTION * area / squared), 2, max_scales))


def displacement_scales(
    vertices: np.ndarray, faces: np.ndarray, *, max_scales: int = MAX_SCALES
) -> int:
    """The number of scales ``K`` :func:`displacement_saliency` chooses for this mesh.

    Parameters
    ----------
    vertices : (n, 3) float
    faces : (m, 3) int
    max_scales : int
        Upper bound.

    Returns
    -------
    int
        ``round(AREA_FRACTION x area / h²)`` clipped to ``[2, max_scales]``, ``h`` the
        root-mean-square edge length; 2 for a mesh without faces or area.
    """
    p, f, _ = unit_mesh(vertices, faces)
    if len(f) == 0:
        return 2
    _, area, squared = surface_measures(p, f)
    return _scales_for(area, squared, max_scales)


def displacement_saliency(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    scales: int | None = None,
    max_scales: int = MAX_SCALES,
) -> np.ndarray:
    """Saliency ``𝓘`` of every vertex as the loss of local detail over a k-ring hierarchy.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions. The result is invariant to rigid motion and uniform scale.
    faces : (m, 3) int
        Triangles as vertex indices in ``[0, n)``; ``m = 0`` gives zeros.
    scales : int, optional
        A fixed ``K >= 2``; ``None`` (default) chooses it from the surface
        (:func:`displacement_scales`).
    max_scales : int
        Upper bound on the chosen ``K``.

    Returns
    -------
    (n,) float64
        ``sum_{k=2..K} |n_i · (P(k)_i - P(k-1)_i)|`` divided by the variance of row ``i`` of
        ``F(K)``, lengths in units of the vertices' RMS distance from their centroid: ``>= 0``,
        0 for isolated and unreferenced vertices and wherever the surface is flat over the
        whole patch.

    Raises
    ------
    ValueError
        For arrays of the wrong shape or type, non-finite vertices, out-of-range indices, or
        parameters out of range.

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.1 and Algorithm 1 (the sentences quoted in the module notes).
    .. [2] M. Desbrun, M. Meyer, P. Schröder and A. H. Barr, "Implicit Fairing of Irregular
       Meshes using Diffusion and Curvature Flow", SIGGRAPH 1999: the umbrella operator's
       tangential drift, and its normal component as mean curvature.
    """
    checked = (
        {"max_scales": max_scales}
        if scales is None
        else {"scales": scales, "max_scales": max_scales}
    )
    for name, value in checked.items():
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 2:
            raise ValueError(f"{name} must be an integer >= 2, not {value!r}")
    p, f, radius = unit_mesh(vertices, faces)
    out = np.zeros(len(p))
    if len(p) == 0 or len(f) == 0 or radius <= 0.0:
        return out
    normals, area, squared = surface_measures(p, f)
    k_max = int(scales) if scales is not None else _scales_for(area, squared, int(max_scales))
    walk = stochastic_matrix(p, f)
    active = np.diff(walk.indptr) > 0
    state = walk @ np.column_stack([p, np.einsum("ij,ij->i", p, p)])  # F(1) [P, |P|²]
    following = np.empty_like(state)
    total = np.zeros(len(p))
    indptr, indices = walk.indptr.astype(np.int64), walk.indices.astype(np.int32)
    with KERNEL_LAUNCH:
        for _ in range(2, k_max + 1):  # D(2) .. D(K); D(1) is left out, as in the paper
            _walk_step(indptr, indices, walk.data, state, following, normals, total)
            state, following = following, state
    spread = state[:, 3] - np.einsum("ij,ij->i", state[:, :3], state[:, :3])
    ok = active & (spread > 0)
    out[ok] = total[ok] / spread[ok]
    return out
