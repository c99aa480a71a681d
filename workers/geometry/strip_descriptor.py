"""Pooled dense SIFT of the normalised best view: the retrieval descriptor the service ranks by.

What it must survive, from the labelled set (``docs/retrieval.md``): moulds and mouldings of
one pattern, scales of 0.6-1.6, 1.5 to 7 repeats of the motif, random phase, roll and pose.
SIFT flow aligns two views pixel by pixel and is thrown by all of these; a bag of local
descriptors is not:

- the best view is turned so the moulding's long axis is horizontal and scaled so its height
  across is :data:`STRIP_HEIGHT` pixels (:func:`workers.geometry.retrieval.normalised_view`),
  and kept whole: no fixed-length crop, so the number of motifs does not matter;
- dense SIFT at every foreground pixel (:func:`workers.geometry.siftflow.dense_sift`, the
  descriptor SIFT flow matches), with its four columns of cells summed: along the run the
  pooling below discards position anyway, and 32 numbers a pixel instead of 128 keep the
  stored vector as small as the old prefilter's;
- pooled over each of :data:`BANDS` horizontal bands of the strip (across the moulding: the
  profile's members and the ornament band stay apart) as the mean and the standard deviation,
  so where along the run a motif sits, and how often it repeats, do not change the vector;
- unit length; the distance is Euclidean, the smaller of the candidate as seen and turned 180
  degrees (a moulding can lie either way up), the turned vector read off the stored one.

Measured on the labelled set (108 scans, leave one out; ``bench/eval_retrieval.py``): p@1
0.833, p@4 0.597 where SIFT flow over every pair scored 0.704 / 0.525 and D2 0.407 / 0.248.
"""

from __future__ import annotations

import numpy as np

from workers.geometry.retrieval import emd_distances, normalised_view
from workers.geometry.siftflow import dense_sift

__all__ = [
    "APPEARANCE_NOVELTY",
    "BANDS",
    "SALIENCY_WEIGHT",
    "STRIP_HEIGHT",
    "appearance_distances",
    "appearance_strip_distances",
    "strip_sift",
    "strip_sift_distances",
    "turned",
]

#: Pixels across the normalised strip (the moulding's height across).
STRIP_HEIGHT: int = 48
#: Horizontal bands the descriptors are pooled over (2, 6 and 8 scored lower).
BANDS: int = 4
# dense SIFT's layout: dimension (4 cy + cx) * 8 + orientation
_CELLS, _ORIENTATIONS = 4, 8
_PER_BAND = 2 * _CELLS * _ORIENTATIONS  # mean and standard deviation of 32 numbers
# the longest strip kept (a 256 px view of a thin moulding is about 1,000 px long at 48 high)
_MAX_LENGTH = 4096
_BACKGROUND = 8
#: Weight of the saliency histogram's earth mover's distance beside the strip-sift distance in
#: :func:`appearance_distances`: half of the ratio of their medians between two scans of the
#: labelled set (0.476 and 0.036). Weights 0.5, 1 and 2 of that ratio gave p@1 0.880, 0.861,
#: 0.870 and p@4 0.725, 0.743, 0.752; 0.5 is kept for the suggestions (enrichment 0.880).
SALIENCY_WEIGHT: float = 0.5 * 0.476 / 0.036
#: An :func:`appearance_distances` beyond which a scan is unlike anything labelled: the 99th
#: percentile of the distance from each labelled scan to its nearest other one (0.755; median
#: 0.275, largest 0.912). The three real scans of busts and a lion lie at 0.78-0.81.
APPEARANCE_NOVELTY: float = 0.75


def strip_sift(best_view: np.ndarray) -> np.ndarray:
    """The pooled dense SIFT of a best view.

    Parameters
    ----------
    best_view : (h, w) uint8
        The object bright on a dark background (what the analysis renders).

    Returns
    -------
    (BANDS x 64,) float64
        Unit length; band by band, the mean then the standard deviation of the 32
        column-summed SIFT numbers over the band's foreground pixels. Zero for a view with
        no foreground.
    """
    strip = normalised_view(best_view, height=STRIP_HEIGHT, length=_MAX_LENGTH)
    columns = np.flatnonzero(strip.max(axis=0) > _BACKGROUND)
    out = np.zeros(BANDS * _PER_BAND)
    if len(columns) == 0:
        return out
    strip = strip[:, columns[0] : columns[-1] + 1]
    if strip.shape[1] < 4:  # dense SIFT needs 4 x 4 pixels
        strip = np.pad(strip, ((0, 0), (0, 4 - strip.shape[1])))
    sift = dense_sift(strip).astype(np.float64)
    h, w = strip.shape
    sift = sift.reshape(h, w, _CELLS, _CELLS, _ORIENTATIONS).sum(axis=3).reshape(h, w, -1)
    foreground = strip > _BACKGROUND
    edges = np.linspace(0, h, BANDS + 1).astype(int)
    for band in range(BANDS):
        rows = slice(edges[band], edges[band + 1])
        values = sift[rows][foreground[rows]]
        if len(values) == 0:
            continue
        part = out[band * _PER_BAND : (band + 1) * _PER_BAND]
        part[: _PER_BAND // 2] = values.mean(axis=0)
        part[_PER_BAND // 2 :] = values.std(axis=0)
    norm = np.linalg.norm(out)
    return out / norm if norm > 0 else out


def turned(descriptors: np.ndarray) -> np.ndarray:
    """The descriptor of the same view turned 180 degrees, read off the descriptor.

    Bands in reverse order, each SIFT's rows of cells reversed, orientations turned by half
    a circle. Against computing it from the turned image: 2.6 % of the vector's length
    (median over the labelled set), the same p@1 and p@4 within 0.007.

    Parameters
    ----------
    descriptors : (..., BANDS x 64) float
        One or more :func:`strip_sift` vectors.

    Returns
    -------
    numpy.ndarray, same shape
    """
    d = np.asarray(descriptors, dtype=np.float64)
    x = d.reshape(*d.shape[:-1], BANDS, 2, _CELLS, _ORIENTATIONS)
    x = np.roll(x[..., ::-1, :, ::-1, :], _ORIENTATIONS // 2, axis=-1)
    return x.reshape(d.shape)


def strip_sift_distances(query: np.ndarray, collection: np.ndarray) -> np.ndarray:
    """Euclidean distances from one :func:`strip_sift` vector to each row of a collection,
    each the smaller of the candidate as seen and turned 180 degrees.

    Parameters
    ----------
    query : (b,) float
    collection : (n, b) float

    Returns
    -------
    (n,) float64
    """
    q = np.asarray(query, dtype=np.float64)
    c = np.asarray(collection, dtype=np.float64).reshape(-1, q.shape[-1])
    as_seen = np.linalg.norm(c - q, axis=1)
    upside_down = np.linalg.norm(turned(c) - q, axis=1)
    return np.minimum(as_seen, upside_down)


def appearance_distances(query: np.ndarray, collection: np.ndarray) -> np.ndarray:
    """Strip-sift distance plus :data:`SALIENCY_WEIGHT` times the saliency histograms' earth
    mover's distance, for vectors that hold a :func:`strip_sift` vector followed by a
    saliency histogram (``workers.geometry.descriptors.saliency_histogram``).

    What the view shows (the ornament's outlines) and how salient the surface is (how much of
    it is ornament, and how sharp) fail on different scans: on the labelled set the two
    together score p@1 0.880 and p@4 0.725 where each alone scored 0.833 / 0.590 (strip-sift)
    and 0.861 / 0.692 (saliency histogram).

    Parameters
    ----------
    query : (BANDS x 64 + bins,) float
    collection : (n, BANDS x 64 + bins) float

    Returns
    -------
    (n,) float64
    """
    q, c = _appearance_rows(query, collection)
    split = BANDS * _PER_BAND
    return appearance_strip_distances(q, c) + SALIENCY_WEIGHT * emd_distances(
        q[split:], c[:, split:]
    )


def appearance_strip_distances(query: np.ndarray, collection: np.ndarray) -> np.ndarray:
    """:func:`strip_sift_distances` of the strip-sift part of appearance vectors alone (so
    strip-sift is ranked without storing its vector twice).

    Parameters
    ----------
    query : (BANDS x 64 + bins,) float
    collection : (n, BANDS x 64 + bins) float

    Returns
    -------
    (n,) float64
    """
    q, c = _appearance_rows(query, collection)
    split = BANDS * _PER_BAND
    return strip_sift_distances(q[:split], c[:, :split])


def _appearance_rows(query: np.ndarray, collection: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q = np.asarray(query, dtype=np.float64)
    return q, np.asarray(collection, dtype=np.float64).reshape(-1, q.shape[-1])
