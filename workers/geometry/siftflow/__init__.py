"""SIFT flow (Liu, Yuen & Torralba, TPAMI 2011): dense correspondence between two images.

Used to compare the grayscale best views of two scans (seed 001 §5.2): "the less the
distortion, the more similar the two images"; the amount of distortion is "the sum of the
positional changes of all points before and after the alignment". See ``docs/siftflow.md``.

What is computed
----------------
**Dense SIFT** (:func:`dense_sift`), one 128-D descriptor per pixel (grid spacing 1, like
Ce Liu's ``mexDenseSIFT(im, cellsize=3, gridspacing=1)``): central-difference gradients;
each pixel's magnitude is split between the two nearest of 8 orientation bins (linear
interpolation in angle); each orientation band is filtered separably with the triangular
(bilinear) kernel ``max(0, 1 - |dx| / cell_size)`` so every pixel is shared bilinearly
between the neighbouring cell centres; 4 x 4 cells of ``cell_size`` px centred on the pixel
(cell centres at ``(j - 1.5) cell_size``) are sampled with clamped borders and weighted by
a Gaussian of sigma = half the descriptor width (``2 cell_size``); the 128-vector is
L2-normalised, clipped at 0.2, renormalised and quantised to ``uint8`` (``round(255 x)``).
A pixel whose whole patch is flat (black background) has the zero descriptor.

**Energy** (quantised SIFT, parameters given on the unit scale and multiplied by 255, as
the reference's ``alpha = 2*255, d = 40*255, gamma = 0.005*255``)::

    E(w) = sum_p  min(|s1(p) - s2(p + w(p))|_1, t)             data
         + sum_p  eta (|u(p)| + |v(p)|)                         small displacement
         + sum_pq min(alpha |u(p) - u(q)|, d) + min(alpha |v(p) - v(q)|, d)   4-neighbours

``t`` (``data_truncation``) is ``None`` by default: the reference ``BPFlow`` has
``IsDataTermTruncated = false``. A target outside image 2 costs the *default matching
score* of the reference: the median of the in-image matching costs of the level (computed
on a fixed stride-7 subsample of them), floored at 1 quantum. :func:`flow_energy` and the
result report the energy divided by 255 (the unit-SIFT scale).

**Optimisation**: dual-layer loopy BP (u and v on two layers joined at each pixel by the
2-D data term; the range term on each node; truncated-L1 smoothness within each layer),
messages computed with the two-pass L1 distance transform then truncated (``O(L)`` per
message, L labels), coarse to fine: a SIFT pyramid (binomial ``[1 3 3 1]/8`` smoothing and
stride-2 decimation of the unit-scale descriptors, requantised), a ``±top_window`` search at
the top level centred on zero, ``±(window + window_growth·l)`` at level ``l`` below centred on
the coarser flow upsampled bilinearly, doubled and rounded (the reference's ±4, ±3, ±2). With
``multigrid`` each level's messages start from BP on 2 x 2 blocks of its own labels (data
terms summed, offsets averaged, eta halved; 2 grids under the top level, ``levels - 1 - l``
under level ``l``), as the reference's ``nHierarchy`` does. At level ``l`` (0 = finest)
``eta`` is multiplied by ``2**l`` (a coarse pixel is ``2**l`` fine ones; the reference passes
``gamma*2^(i-1)``).
The schedule of an iteration is: dual-layer update, horizontal sweep left→right then
right→left (rows in parallel), dual-layer update, vertical sweeps down then up (columns in
parallel). After each iteration the labels minimising the beliefs are scored with the exact
energy; the lowest-energy labelling seen (including the initial one, i.e. the propagated
coarse flow) is kept. Every row/column is updated by the same operations whatever the
thread count, so the result does not depend on it.

The flow maps pixel ``(y, x)`` of image 1 to ``(y + v, x + u)`` of image 2; the images
may have different sizes.

Layout: :mod:`.sift` (dense SIFT, pyramid), :mod:`.bp` (the BP kernels) and :mod:`.flow`
(the driver and the scores).
"""

# _effective_levels and _upsample_flow: bench/bench_siftflow.py reaches them as sf._name.
from workers.geometry.siftflow.flow import (
    SiftFlowResult,
    flow_energy,
    sift_flow,
    siftflow_distance,
)
from workers.geometry.siftflow.flow import _effective_levels as _effective_levels
from workers.geometry.siftflow.flow import _upsample_flow as _upsample_flow
from workers.geometry.siftflow.sift import MIN_SIZE, dense_sift, sift_pyramid

__all__ = [
    "MIN_SIZE",
    "SiftFlowResult",
    "dense_sift",
    "flow_energy",
    "sift_flow",
    "sift_pyramid",
    "siftflow_distance",
]
