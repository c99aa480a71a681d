"""Saliency as the loss of detail under heat flow on the surface: the *diffusion* reading of
seed 001 §5.1, the default since the displacement reading's Fig. 8 measured 0.77.

The displacement reading (:mod:`workers.geometry.displacement_saliency`) moves the vertex
matrix by the stochastic Laplacian of Eq. (5), a random walk on the mesh *graph*. Its steps
depend on the triangulation: on one surface, a full mesh and its 10 % QSlim simplification
gave Spearman 0.46-0.84 (``docs/saliency.md``: with the full mesh's vertices projected onto
the simplified surface, the geometry change alone scores 0.96-0.99; the rest is the
triangulation). This reading keeps every sentence of §5.1 and replaces the graph walk by the
walk the graph walk approximates, Brownian motion on the surface:

- "the vertex matrix is **updated by a stochastic matrix in each iteration**, which in fact
  describes the transitions of a Markov chain": ``P(k) = H P(k-1)`` with
  ``H = (M + τ L)⁻¹ M``, one implicit step of the heat equation (``L`` the cotangent
  Laplacian, ``M`` the lumped mass). Its rows sum to one (``L 1 = 0``); on a Delaunay
  mesh its entries are non-negative, so it is a Markov matrix, and its transitions are those
  of Brownian motion over time ``τ``, whatever the triangulation (Desbrun et al. 1999,
  implicit fairing).
- "the k-th ... gives **the k-step transition probability** ... a connected k-ring
  neighbourhood": row ``i`` of ``H^k`` is the heat kernel at time ``t_k = k τ`` around
  vertex ``i``: neighbourhoods of radius about ``2 sqrt(t_k)`` that grow with ``k``.
- "we essentially perform **a displacement in a k-ring neighbourhood for each vertex**. Such
  a vertex displacement leads to **the loss of local surface details** and a hierarchy of
  meshes with multiple scales of details is formed. **The more salient the vertices, the more
  the loss of corresponding local details**": ``D(k)_i = |n_i · (P(k)_i - P(k-1)_i)| / 2τ``,
  the normal displacement of step ``k``. Under heat flow ``dP/dt = Δ P = 2 H n`` (``H`` the
  mean curvature), so ``D(k)`` is ``|H|`` at the scale ``t_k``: zero on a plane, ``1/r`` on
  a sphere of radius ``r``.
- "the aggregation of the difference maps at all scales **excluding the first one** in order
  to avoid being affected by noise perturbation": ``𝓘 = sum_{k=2..K} w_k D(k) / sum w_k``.

Choices the paper does not make, each measured (``bench/bench_fig8.py``, ``docs/saliency.md``):

- **Scales from the surface**: the total time is ``T = TIME_FRACTION x area`` in
  :data:`STEPS` equal steps, so a mesh and its simplification diffuse over the same patches.
- **Equal weight per octave of scale**: ``w_k = 1 / t_k``, so the fine scales count as much as
  the coarse ones (uniform weights favour the coarsest patches: Fig. 8 0.965 / 0.910, but the
  ornament AUC on leaf, anthemion and guilloche fell below the literal reading's).
- **Only the normal component**: the tangential part is the drift along the surface.
- **Own cotangent weights**, not ``robust-laplacian`` (used by the HKS): on Fig. 8 at 30 k
  vertices median 0.935 against 0.916, and 0.17 s against 0.59 s at 100 k vertices.
- **Large meshes on a coarser copy**: the factorisation of ``M + τ L`` fills in faster than
  the mesh grows (39 s and 4.4 GB at 1.1 M vertices), and the result is insensitive to the
  triangulation (that is what Fig. 8 measures), so above :data:`DIRECT_VERTICES` it is
  computed on a vertex clustering to about that many vertices and carried back by cell
  (:func:`workers.geometry.decimate.cluster_decimate`). Against the direct result on 300 k
  vertex mouldings: Spearman 0.966-0.992, in 0.5 s against 5.2 s; a quadric simplification
  instead scored 0.995-0.998 but took 1.8 s.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from workers.geometry.decimate import cluster_decimate
from workers.geometry.surface_measures import surface_measures, unit_mesh

__all__ = ["DIRECT_VERTICES", "STEPS", "TIME_FRACTION", "cotangent_laplacian", "diffusion_saliency"]

#: Total diffusion time ``T = TIME_FRACTION x area``: patches of radius about
#: ``2 sqrt(T) = 0.09 sqrt(area)``. Chosen on Fig. 8 and the ornament AUC together
#: (``docs/saliency.md``).
TIME_FRACTION: float = 0.002
#: Implicit steps (scales) of ``T / STEPS`` each; the finest scale is ``T / STEPS``.
STEPS: int = 20
#: Above this many vertices the saliency is computed on a clustering to about this size (the
#: direct solve costs about 0.8 s at 80 k vertices, 5 s at 300 k).
DIRECT_VERTICES: int = 80_000
# a face whose doubled area is below this fraction of the median counts as degenerate
_DEGENERATE_FRACTION = 1e-10


def cotangent_laplacian(p: np.ndarray, f: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """The cotangent Laplacian (positive semi-definite) and the lumped (barycentric) mass.

    Parameters
    ----------
    p : (n, 3) float64
    f : (m, 3) int64, valid indices

    Returns
    -------
    stiffness : (n, n) scipy.sparse.csc_matrix
        ``L_ij = -(cot α_ij + cot β_ij) / 2`` on edges, rows summing to zero: the linear
        finite-element stiffness matrix, positive semi-definite on any triangulation.
    mass : (n,) float64
        A third of the area of the faces around each vertex.

    Faces with (nearly) no area contribute to neither: their cotangents are unbounded.
    """
    n = len(p)
    corners = p[f]
    doubled = np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    keep = doubled > _DEGENERATE_FRACTION * (np.median(doubled) if len(doubled) else 0.0)
    f, corners, doubled = f[keep], corners[keep], doubled[keep]
    rows, cols, weights = [], [], []
    for apex in range(3):  # the angle at `apex` faces the edge between the other two
        i, j = (apex + 1) % 3, (apex + 2) % 3
        u = corners[:, i] - corners[:, apex]
        w = corners[:, j] - corners[:, apex]
        rows.append(f[:, i])
        cols.append(f[:, j])
        weights.append(0.5 * np.einsum("ij,ij->i", u, w) / doubled)
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    off = sp.coo_matrix((np.r_[w, w], (np.r_[r, c], np.r_[c, r])), shape=(n, n)).tocsr()
    stiffness = sp.diags(np.asarray(off.sum(axis=1)).ravel()) - off
    mass = np.bincount(f.ravel(), weights=np.repeat(doubled / 6.0, 3), minlength=n)
    return stiffness.tocsc(), mass


def _direct(p: np.ndarray, f: np.ndarray, steps: int) -> np.ndarray:
    normals, area, _ = surface_measures(p, f)
    out = np.zeros(len(p))
    if area <= 0.0:
        return out
    stiffness, mass = cotangent_laplacian(p, f)
    # vertices of no (non-degenerate) face keep a zero row in L: give them a mass so that
    # M + τL stays positive definite; they then never move
    mass = np.where(mass > 0, mass, np.median(mass[mass > 0]))
    tau = TIME_FRACTION * area / steps
    step = splu(
        (sp.diags(mass) + tau * stiffness).tocsc(),
        permc_spec="MMD_AT_PLUS_A",  # symmetric ordering: a third of COLAMD's fill here
        options={"SymmetricMode": True},
    )
    state = p.copy()
    weights = 1.0 / np.arange(1, steps + 1)  # 1 / t_k, t_k = k τ
    for k in range(1, steps + 1):
        following = step.solve(mass[:, None] * state)
        if k >= 2:  # D(1) left out, as in the paper
            moved = np.einsum("ij,ij->i", following - state, normals)
            out += weights[k - 1] * np.abs(moved)
        state = following
    return out / (2.0 * tau * weights[1:].sum())


def diffusion_saliency(
    vertices: np.ndarray,
    faces: np.ndarray,
    *,
    steps: int = STEPS,
    direct_vertices: int = DIRECT_VERTICES,
) -> np.ndarray:
    """Saliency ``𝓘`` of every vertex as the loss of local detail under heat flow.

    Parameters
    ----------
    vertices : (n, 3) float
        Vertex positions. The result is invariant to rigid motion and uniform scale.
    faces : (m, 3) int
        Triangles as vertex indices in ``[0, n)``; ``m = 0`` gives zeros.
    steps : int
        Scales ``K >= 2`` over the same total time ``TIME_FRACTION x area``.
    direct_vertices : int
        Meshes with more vertices are computed on a vertex clustering to about this many
        vertices, and each vertex takes its cell's value (module notes).

    Returns
    -------
    (n,) float64
        The weighted mean over scales of ``|n · ΔP| / 2τ``, in units of the inverse RMS radius
        of the vertices about their centroid: about ``|H|`` (mean curvature) at the patch
        scale, so ``>= 0``, 0 on a plane, and 0 for vertices of no face.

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
       Meshes using Diffusion and Curvature Flow", SIGGRAPH 1999: the implicit step
       ``(M + τL) P' = M P`` and ``ΔP = 2 H n``.
    """
    for name, value, least in (("steps", steps, 2), ("direct_vertices", direct_vertices, 100)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            raise ValueError(f"{name} must be an integer >= {least}, not {value!r}")
    p, f, radius = unit_mesh(vertices, faces)
    out = np.zeros(len(p))
    if len(f) == 0 or radius <= 0.0:
        return out
    used = np.zeros(len(p), dtype=bool)
    used[f.ravel()] = True
    if used.sum() <= direct_vertices:
        out = _direct(p, f, int(steps))
    else:
        coarse = cluster_decimate(p, f, target_faces=2 * int(direct_vertices))
        out = _direct(coarse.vertices, coarse.faces, int(steps))[coarse.inverse]
    out[~used] = 0.0
    return out
