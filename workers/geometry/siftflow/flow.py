"""The SIFT flow driver: parameters, coarse-to-fine BP over the SIFT pyramid
(:func:`sift_flow`), the energy of any flow (:func:`flow_energy`) and the image
dissimilarity built on it (:func:`siftflow_distance`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from workers.geometry.siftflow.bp import (
    _data_term,
    _decide,
    _dual_update,
    _fill_outside,
    _flow_data,
    _hsweeps,
    _labelling_energy,
    _vsweeps,
)
from workers.geometry.siftflow.sift import MIN_SIZE, QUANT, _as_image, dense_sift, sift_pyramid

__all__ = ["SiftFlowResult", "flow_energy", "sift_flow", "siftflow_distance"]

# ----------------------------------------------------------------------------- driver


class SiftFlowResult(NamedTuple):
    """SIFT flow of image 1 into image 2.

    u, v : (h1, w1) int64
        Horizontal and vertical displacement: pixel (y, x) of image 1 matches
        (y + v, x + u) of image 2 (which may lie outside image 2, see ``outside_cost``).
    energy : float
        E(w) of the returned flow at the finest level, on the unit-SIFT scale (quantised
        energy / 255).
    data_energy : float
        Its data part (sum of the SIFT L1 distances / 255, outside targets included).
    displacement : float
        Mean over the pixels of image 1 of ``|u| + |v|`` (pixels); the seed's "sum of the
        positional changes" is ``displacement * h1 * w1``.
    outside_cost : float
        The cost (unit scale) charged for a target outside image 2 at the finest level.

    References
    ----------
    .. [1] C. Liu, J. Yuen and A. Torralba, "SIFT Flow: Dense Correspondence across Scenes
       and its Applications", IEEE TPAMI 33(5), 2011.
    .. [2] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2: "the sum of the positional changes of all points".
    """

    u: NDArray[np.int64]
    v: NDArray[np.int64]
    energy: float
    data_energy: float
    displacement: float
    outside_cost: float


def _check_params(
    alpha: float,
    d: float,
    eta: float,
    levels: int,
    top_window: int,
    window: int,
    iterations: int,
    top_iterations: int,
    data_truncation: float | None,
    window_growth: int = 0,
    multigrid: bool = False,
) -> None:
    if not isinstance(multigrid, bool | np.bool_):
        raise TypeError("multigrid must be a bool")
    for name, val in (("alpha", alpha), ("d", d), ("eta", eta)):
        if not np.isfinite(val) or val < 0:
            raise ValueError(f"{name} must be finite and >= 0, got {val!r}")
    if d == 0:
        raise ValueError("d must be > 0")
    for name, ival, lo in (
        ("levels", levels, 1),
        ("top_window", top_window, 0),
        ("window", window, 0),
        ("iterations", iterations, 1),
        ("top_iterations", top_iterations, 1),
        ("window_growth", window_growth, 0),
    ):
        if isinstance(ival, bool) or not isinstance(ival, int | np.integer):
            raise TypeError(f"{name} must be an integer")
        if ival < lo:
            raise ValueError(f"{name} must be >= {lo}, got {ival}")
    if data_truncation is not None and (not np.isfinite(data_truncation) or data_truncation <= 0):
        raise ValueError("data_truncation must be None or a finite value > 0")


def _upsample_flow(flow: NDArray[np.float64], h: int, w: int) -> NDArray[np.int32]:
    """Coarse flow (2, hc, wc) to (2, h, w): bilinear at (y - 0.5) / 2, doubled, rounded."""
    hc, wc = flow.shape[1:]
    yc = np.clip((np.arange(h) - 0.5) / 2.0, 0, hc - 1)
    xc = np.clip((np.arange(w) - 0.5) / 2.0, 0, wc - 1)
    y0 = np.floor(yc).astype(np.int64)
    x0 = np.floor(xc).astype(np.int64)
    y1 = np.minimum(y0 + 1, hc - 1)
    x1 = np.minimum(x0 + 1, wc - 1)
    fy = (yc - y0)[:, None]
    fx = (xc - x0)[None, :]
    out = np.empty((2, h, w), dtype=np.int32)
    for p in range(2):
        f = flow[p]
        top = f[y0][:, x0] * (1 - fx) + f[y0][:, x1] * fx
        bot = f[y1][:, x0] * (1 - fx) + f[y1][:, x1] * fx
        out[p] = np.rint(2.0 * (top * (1 - fy) + bot * fy)).astype(np.int32)
    return out


def _outside_value(dat: NDArray[np.float32]) -> float:
    sample = dat.reshape(-1)[::7]
    sample = sample[sample >= 0]
    if sample.size == 0:
        return 1.0
    return max(float(np.median(sample)), 1.0)


def _range_term(off: NDArray[np.int32], win: int, gamma: float) -> NDArray[np.float32]:
    lab = np.arange(-win, win + 1, dtype=np.float64)
    return (gamma * np.abs(off[..., None] + lab)).astype(np.float32)


TOP_HIERARCHY = 2  # coarser grids under the top level (SIFTflowc2f.m passes 2)
COARSE_ITERATIONS = 5  # per coarser grid of the within-level multigrid (the reference: 20 BP_S)


def _coarser_grid(
    dat: NDArray[np.float32], off: NDArray[np.int32]
) -> tuple[NDArray[np.float32], NDArray[np.int32]]:
    """The label grid of one level on 2 x 2 blocks (the reference's ``generateCoarserLevel``):
    the blocks' data terms summed label by label, their offsets averaged (truncated)."""
    h, w = dat.shape[:2]
    hc, wc = -(-h // 2), -(-w // 2)
    dat_c = np.zeros((hc, wc) + dat.shape[2:], dtype=np.float32)
    off_sum = np.zeros((2, hc, wc), dtype=np.int64)
    count = np.zeros((hc, wc), dtype=np.int64)
    for dy in (0, 1):
        for dx in (0, 1):
            part = dat[dy::2, dx::2]
            ph, pw = part.shape[:2]
            dat_c[:ph, :pw] += part
            off_sum[:, :ph, :pw] += off[:, dy::2, dx::2]
            count[:ph, :pw] += 1
    off_c = np.trunc(off_sum / count).astype(np.int32)
    return dat_c, off_c


def _solve_grid(
    dat: NDArray[np.float32],
    off: NDArray[np.int32],
    win: int,
    s: float,
    trunc: float,
    gamma: float,
    iterations: int,
    hierarchy: int,
    track: bool = True,
) -> tuple[NDArray[np.int32], float, float, NDArray[np.float32], NDArray[np.float32]]:
    """Dual-layer BP on one grid; returns the best labelling seen, its energy and data energy
    (when ``track``) and the messages. With ``hierarchy`` > 0 the messages start from those
    of the same problem on 2 x 2 blocks (recursively), as the reference's ``MessagePassing``
    does: long-range agreement then needs a few coarse sweeps instead of many fine ones."""
    h, w = dat.shape[:2]
    nl = 2 * win + 1
    rng = _range_term(off, win, gamma)
    s32, trunc32 = np.float32(s), np.float32(trunc)
    if hierarchy > 0 and min(h, w) >= 2:
        dat_c, off_c = _coarser_grid(dat, off)
        # the reference halves gamma on the coarser grid (BPFlow::generateCoarserLevel)
        _, _, _, msg_c, dual_c = _solve_grid(
            dat_c, off_c, win, s, trunc, gamma / 2, COARSE_ITERATIONS, hierarchy - 1, False
        )
        msg = np.ascontiguousarray(msg_c.repeat(2, axis=2).repeat(2, axis=3)[:, :, :h, :w])
        dual = np.ascontiguousarray(dual_c.repeat(2, axis=1).repeat(2, axis=2)[:, :h, :w])
    else:
        msg = np.zeros((2, 4, h, w, nl), dtype=np.float32)
        dual = np.zeros((2, h, w, nl), dtype=np.float32)
    labels = np.full((2, h, w), win, dtype=np.int32)
    best = labels.copy()
    best_e = best_d = np.inf
    if track:
        best_e, best_d = _labelling_energy(dat, rng, off, labels, s, trunc)
    for _ in range(iterations):
        # the dual (data) update first: sweeping before any data has reached the layers
        # would spread nothing but the range term, a strong pull to zero flow
        _dual_update(msg, dual, rng, dat)
        _hsweeps(msg, dual, rng, off, s32, trunc32)
        _dual_update(msg, dual, rng, dat)
        _vsweeps(msg, dual, rng, off, s32, trunc32)
        if not track:
            continue
        _decide(msg, dual, rng, labels)
        e, ed = _labelling_energy(dat, rng, off, labels, s, trunc)
        if e < best_e:
            best_e, best_d = e, ed
            best[:] = labels
    return best, best_e, best_d, msg, dual


def _bp_level(
    s1: NDArray[np.uint8],
    s2: NDArray[np.uint8],
    off: NDArray[np.int32],
    win: int,
    s: float,
    trunc: float,
    gamma: float,
    iterations: int,
    data_trunc: float,
    hierarchy: int = 0,
) -> tuple[NDArray[np.int32], float, float, float]:
    """One level: returns the flow (2, h, w), its energy and data energy (quantised), and
    the outside cost used."""
    dat = _data_term(s1, s2, off, win, data_trunc)
    outside = min(_outside_value(dat), data_trunc)
    _fill_outside(dat, outside)
    best, best_e, best_d, _, _ = _solve_grid(dat, off, win, s, trunc, gamma, iterations, hierarchy)
    return off + best - win, best_e, best_d, outside


def sift_flow(
    image1: ArrayLike,
    image2: ArrayLike,
    *,
    alpha: float = 2.0,
    d: float = 40.0,
    eta: float = 0.005,
    levels: int = 4,
    top_window: int = 10,
    window: int = 2,
    iterations: int = 2,
    top_iterations: int = 8,
    data_truncation: float | None = None,
    cell_size: int = 3,
    window_growth: int = 1,
    multigrid: bool = True,
) -> SiftFlowResult:
    """SIFT flow of ``image1`` into ``image2`` (both 2-D, any sizes).

    ``alpha``, ``d``, ``eta`` and ``data_truncation`` are on the unit-SIFT scale (x 255
    internally on the quantised descriptors). ``iterations`` (``top_iterations`` at the
    top level) are full BP iterations, each = 4 directional sweeps of both layers + 2
    dual-layer updates (about 4 of the reference's ``BP_S`` passes). The number of levels
    is reduced if the smaller image is too small for ``levels`` halvings (the top level
    keeps at least 4 px a side).

    Parameters
    ----------
    image1 : (h1, w1) uint8 or float
        Grayscale, each side at least 4 px.
    image2 : (h2, w2) uint8 or float
        Grayscale, each side at least 4 px; any size.
    alpha : float, default 2.0
        Smoothness weight (unit-SIFT scale).
    d : float, default 40.0
        Smoothness truncation, > 0.
    eta : float, default 0.005
        Small-displacement weight, doubled at each coarser level.
    levels : int, default 4
        Pyramid levels (fewer for small images).
    top_window : int, default 10
        Search radius at the top level, pixels, centred on zero flow.
    window : int, default 2
        Search radius at the finest level, around the upsampled coarser flow.
    iterations : int, default 2
        BP iterations per level below the top.
    top_iterations : int, default 8
        BP iterations at the top level.
    data_truncation : float, optional
        Truncation of the data term; ``None`` (the reference's default): untruncated.
    cell_size : int, default 3
        Dense SIFT cell size, pixels.
    window_growth : int, default 1
        The search radius at level ``l`` below the top is ``window + window_growth * l``
        (the reference's ``SIFTflowc2f``: ±4, ±3, ±2 on four levels).
    multigrid : bool, default True
        Start each level's messages from BP on 2 x 2 blocks of its own labels (the
        reference's ``nHierarchy``: 2 coarser grids under the top level, ``levels - 1 - l``
        under level ``l``; :data:`COARSE_ITERATIONS` each). With it, 2 iterations per level
        reach a lower energy than the reference's 18–30 passes
        (``bench/bench_siftflow_reference.py``, ``docs/siftflow.md``).

    Returns
    -------
    SiftFlowResult
        ``u``, ``v`` (h1, w1) int64 and the energies at the finest level.

    Raises
    ------
    TypeError
        If an integer parameter is not an integer.
    ValueError
        If a parameter is out of range or an image is not a finite 2-D array of at least
        4 x 4.

    References
    ----------
    .. [1] C. Liu, J. Yuen and A. Torralba, "SIFT Flow: Dense Correspondence across Scenes
       and its Applications", IEEE TPAMI 33(5), 2011: the energy (truncated L1 data and
       smoothness, small displacement), the dual-layer loopy BP and the coarse-to-fine
       matching.
    .. [2] P. F. Felzenszwalb and D. P. Huttenlocher, "Efficient Belief Propagation for Early
       Vision", International Journal of Computer Vision 70(1), 2006: the linear-time
       min-convolution of the truncated-L1 messages.
    .. [3] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2: SIFT flow between two best views.
    """
    _check_params(
        alpha, d, eta, levels, top_window, window, iterations, top_iterations, data_truncation,
        window_growth, multigrid,
    )  # fmt: skip
    img1 = _as_image(image1, "image1")
    img2 = _as_image(image2, "image2")
    sift1 = dense_sift(img1, cell_size=cell_size)
    sift2 = dense_sift(img2, cell_size=cell_size)
    return _flow_from_sift(
        sift1,
        sift2,
        alpha=alpha,
        d=d,
        eta=eta,
        levels=levels,
        top_window=top_window,
        window=window,
        iterations=iterations,
        top_iterations=top_iterations,
        data_truncation=data_truncation,
        window_growth=window_growth,
        multigrid=multigrid,
    )


def _effective_levels(shape1: tuple[int, ...], shape2: tuple[int, ...], levels: int) -> int:
    side = min(shape1[0], shape1[1], shape2[0], shape2[1])
    n = 1
    while n < levels and -(-side // (2**n)) >= MIN_SIZE:
        n += 1
    return n


def _flow_from_sift(
    sift1: NDArray[np.uint8],
    sift2: NDArray[np.uint8],
    *,
    alpha: float,
    d: float,
    eta: float,
    levels: int,
    top_window: int,
    window: int,
    iterations: int,
    top_iterations: int,
    data_truncation: float | None,
    window_growth: int,
    multigrid: bool,
) -> SiftFlowResult:
    nlev = _effective_levels(sift1.shape, sift2.shape, levels)
    pyr1 = sift_pyramid(sift1, nlev)
    pyr2 = sift_pyramid(sift2, nlev)
    s = alpha * QUANT
    trunc = d * QUANT
    data_trunc = np.inf if data_truncation is None else data_truncation * QUANT
    flow: NDArray[np.int32] | None = None
    energy = data_energy = outside = 0.0
    for lev in range(nlev - 1, -1, -1):
        h, w = pyr1[lev].shape[:2]
        if flow is None:
            off = np.zeros((2, h, w), dtype=np.int32)
            win, its = top_window, top_iterations
            hierarchy = TOP_HIERARCHY
        else:
            off = _upsample_flow(flow.astype(np.float64), h, w)
            # the reference widens the search on the coarser levels (wsize + i - 1)
            win, its = window + window_growth * lev, iterations
            hierarchy = nlev - 1 - lev
        gamma = eta * QUANT * (2.0**lev)
        flow, energy, data_energy, outside = _bp_level(
            pyr1[lev],
            pyr2[lev],
            off,
            win,
            s,
            trunc,
            gamma,
            its,
            data_trunc,
            hierarchy if multigrid else 0,
        )
    assert flow is not None
    u = flow[0].astype(np.int64)
    v = flow[1].astype(np.int64)
    return SiftFlowResult(
        u=u,
        v=v,
        energy=energy / QUANT,
        data_energy=data_energy / QUANT,
        displacement=float(np.mean(np.abs(u) + np.abs(v))),
        outside_cost=outside / QUANT,
    )


def flow_energy(
    sift1: NDArray[np.uint8],
    sift2: NDArray[np.uint8],
    u: ArrayLike,
    v: ArrayLike,
    *,
    alpha: float = 2.0,
    d: float = 40.0,
    eta: float = 0.005,
    outside_cost: float | None = None,
    data_truncation: float | None = None,
) -> float:
    """E(u, v) of any integer flow on the unit-SIFT scale (see the module docstring).

    ``sift1``/``sift2`` are :func:`dense_sift` outputs. A target outside image 2 costs
    ``outside_cost`` (unit scale); ``None`` uses the median of the flow's in-image data
    costs (floored at 1/255), a stand-in for the reference's default matching score — pass
    :attr:`SiftFlowResult.outside_cost` to reproduce the energy of a result.

    Parameters
    ----------
    sift1 : (h1, w1, c) uint8
        :func:`dense_sift` of image 1.
    sift2 : (h2, w2, c) uint8
        :func:`dense_sift` of image 2.
    u, v : (h1, w1) int
        The flow: pixel ``(y, x)`` of image 1 to ``(y + v, x + u)`` of image 2.
    alpha, d, eta, data_truncation : float
        As in :func:`sift_flow`.
    outside_cost : float, optional
        The cost of a target outside image 2 (unit scale).

    Returns
    -------
    float
        E(u, v) / 255: data + small-displacement + smoothness terms.

    Raises
    ------
    ValueError
        If the shapes disagree or the flow is not integer.

    References
    ----------
    .. [1] C. Liu, J. Yuen and A. Torralba, "SIFT Flow: Dense Correspondence across Scenes
       and its Applications", IEEE TPAMI 33(5), 2011: the SIFT flow energy.
    """
    s1 = np.ascontiguousarray(sift1, dtype=np.uint8)
    s2 = np.ascontiguousarray(sift2, dtype=np.uint8)
    if s1.ndim != 3 or s2.ndim != 3 or s1.shape[2] != s2.shape[2]:
        raise ValueError("sift1 and sift2 must be (h, w, c) arrays with the same c")
    uu = np.ascontiguousarray(u, dtype=np.float64)
    vv = np.ascontiguousarray(v, dtype=np.float64)
    if uu.shape != s1.shape[:2] or vv.shape != s1.shape[:2]:
        raise ValueError("u and v must have the shape of sift1's image")
    if not (np.all(uu == np.round(uu)) and np.all(vv == np.round(vv))):
        raise ValueError("u and v must be integer flows")
    ui = uu.astype(np.int64)
    vi = vv.astype(np.int64)
    trunc = np.inf if data_truncation is None else data_truncation * QUANT
    data = _flow_data(s1, s2, ui, vi, trunc)
    inside = data >= 0
    if outside_cost is None:
        oc = max(float(np.median(data[inside])), 1.0) if inside.any() else 1.0
        oc = min(oc, trunc)
    else:
        oc = outside_cost * QUANT
    e_data = float(data[inside].sum()) + oc * float((~inside).sum())
    e_range = eta * QUANT * float(np.abs(ui).sum() + np.abs(vi).sum())
    s = alpha * QUANT
    t = d * QUANT
    e_smooth = 0.0
    for f in (ui, vi):
        e_smooth += float(np.minimum(s * np.abs(np.diff(f, axis=1)), t).sum())
        e_smooth += float(np.minimum(s * np.abs(np.diff(f, axis=0)), t).sum())
    return (e_data + e_range + e_smooth) / QUANT


def siftflow_distance(
    image1: ArrayLike,
    image2: ArrayLike,
    *,
    score: str = "energy",
    symmetric: bool = False,
    **kw: object,
) -> float:
    """Dissimilarity of two images by SIFT flow (lower = more similar).

    ``score``:

    - ``"energy"`` (default): the alignment energy per pixel of image 1 (SIFT residual
      after alignment + the smoothness and range cost of the distortion that bought it);
    - ``"displacement"`` (the seed's §5.2 literal reading): mean ``|u| + |v|`` of the flow,
      i.e. the sum of the positional changes divided by the number of pixels. It is
      degenerate where nothing matches better (other patterns) or everything matches
      equally (black background): the flow then stays at zero and looks "similar";
    - ``"data"``: the data (SIFT matching) energy per pixel after alignment.

    See ``docs/siftflow.md`` for the comparison on rendered best views.
    ``symmetric=True`` averages the score of both directions. ``kw`` goes to
    :func:`sift_flow`.

    Parameters
    ----------
    image1 : (h1, w1) uint8 or float
    image2 : (h2, w2) uint8 or float
        Grayscale images (best views), any sizes of at least 4 x 4.
    score : {"energy", "displacement", "data"}, default "energy"
        What to report, above.
    symmetric : bool, default False
        Average the scores of 1 → 2 and 2 → 1.
    **kw
        Parameters of :func:`sift_flow`.

    Returns
    -------
    float
        The dissimilarity, >= 0.

    Raises
    ------
    ValueError
        If ``score`` is unknown (or as :func:`sift_flow`).

    References
    ----------
    .. [1] Seed 001, "Analysing the Decorative Style of 3D Heritage Collections based on
       Shape Saliency", §5.2: "the less the distortion, the more similar the two images",
       measured as "the sum of the positional changes of all points".
    .. [2] C. Liu, J. Yuen and A. Torralba, "SIFT Flow: Dense Correspondence across Scenes
       and its Applications", IEEE TPAMI 33(5), 2011.
    """
    if score not in ("displacement", "energy", "data"):
        raise ValueError(f"unknown score {score!r}; use 'displacement', 'energy' or 'data'")

    def one(a: ArrayLike, b: ArrayLike) -> float:
        r = sift_flow(a, b, **kw)  # type: ignore[arg-type]
        n = r.u.size
        if score == "displacement":
            return r.displacement
        if score == "energy":
            return r.energy / n
        return r.data_energy / n

    val = one(image1, image2)
    if symmetric:
        val = 0.5 * (val + one(image2, image1))
    return float(val)
