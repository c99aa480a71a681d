"""A metric learned from the collection's curated labels: shrinkage linear discriminant
analysis of the stored descriptor vectors (issue 17's "learned metric over curated labels").

The directions that separate the curated patterns best relative to the spread within
each pattern (Fisher's criterion) are found from the labelled scans. Scans are then
compared by Euclidean distance in those directions. Shrinking the within-pattern
scatter towards a multiple of the identity keeps the solve stable with fewer labelled
scans than dimensions (108 against 288 on the labelled set).

Measured on the labelled set (``bench/bench_served_retrieval.py``, each query's own label
left out of the fit): p@4 0.905 against appearance's 0.725. On the seed-7 split, queried
against the seed-2026 collection with the metric fitted there: 0.898 against 0.729
(``bench/bench_retrieval_splits.py --method learned``).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["SHRINKAGE", "Discriminant", "discriminant_distances", "fit_discriminant"]

#: Weight of the identity in the within-pattern scatter. 0.03–0.1 scored alike on the
#: labelled set (p@4 0.905–0.917); 0.2 lost 0.03.
SHRINKAGE = 0.1
#: A pattern needs this many labelled scans to count. With fewer than two such patterns
#: there is nothing to separate, and no metric is fitted.
MIN_PER_PATTERN = 2


class Discriminant(NamedTuple):
    """``mean`` (b,) and ``axes`` (b, d): a vector ``x`` maps to ``(x - mean) @ axes``."""

    mean: np.ndarray
    axes: np.ndarray


def fit_discriminant(
    vectors: np.ndarray, labels: Sequence[str], *, shrinkage: float = SHRINKAGE
) -> Discriminant | None:
    """Fisher discriminant axes of labelled vectors, or ``None`` when fewer than two patterns
    have :data:`MIN_PER_PATTERN` scans.

    Parameters
    ----------
    vectors : (n, b) float
        The labelled scans' descriptors.
    labels : sequence of str
        One pattern per row (a scan with several patterns is given once per pattern).
    shrinkage : float
        In [0, 1]: the within-pattern scatter ``S_w`` becomes
        ``(1 - shrinkage) S_w + shrinkage tr(S_w) / b I``.

    Returns
    -------
    Discriminant or None
        At most (patterns - 1) axes, most discriminative first.

    Raises
    ------
    ValueError
        If the shapes disagree or ``shrinkage`` is outside [0, 1].

    References
    ----------
    .. [1] R. A. Fisher, "The use of multiple measurements in taxonomic problems", Annals of
       Eugenics 7(2), 1936.
    .. [2] J. H. Friedman, "Regularized discriminant analysis", Journal of the American
       Statistical Association 84(405), 1989: shrinking the scatter towards the identity.
    """
    x = np.asarray(vectors, dtype=np.float64)
    if x.ndim != 2 or len(x) != len(labels):
        raise ValueError("vectors must be (n, b) with one label per row")
    if not 0.0 <= shrinkage <= 1.0:
        raise ValueError(f"shrinkage must be in [0, 1], not {shrinkage}")
    names, counts = np.unique(np.asarray(labels, dtype=object), return_counts=True)
    kept = {name for name, count in zip(names, counts, strict=True) if count >= MIN_PER_PATTERN}
    if len(kept) < 2:
        return None
    rows = np.array([label in kept for label in labels])
    x, y = x[rows], np.asarray(labels, dtype=object)[rows]
    mean = x.mean(axis=0)
    within = np.zeros((x.shape[1], x.shape[1]))
    between = np.zeros_like(within)
    for name in sorted(kept):
        part = x[y == name]
        centre = part.mean(axis=0)
        within += (part - centre).T @ (part - centre)
        between += len(part) * np.outer(centre - mean, centre - mean)
    within /= len(x)
    between /= len(x)
    scale = np.trace(within) / len(within)
    within = (1.0 - shrinkage) * within + shrinkage * max(scale, 1e-12) * np.eye(len(within))
    # S_b v = λ S_w v through the Cholesky factor of S_w: a symmetric problem, real axes
    factor = np.linalg.cholesky(within)
    inverse = np.linalg.inv(factor)
    values, vectors_ = np.linalg.eigh(inverse @ between @ inverse.T)
    order = np.argsort(values)[::-1][: len(kept) - 1]
    axes = inverse.T @ vectors_[:, order]
    return Discriminant(mean, axes)


def discriminant_distances(
    query: np.ndarray, collection: np.ndarray, discriminant: Discriminant
) -> np.ndarray:
    """Euclidean distances from a (b,) query to each row of an (n, b) collection along the
    discriminant's axes -> (n,) float64."""
    q = (np.asarray(query, dtype=np.float64) - discriminant.mean) @ discriminant.axes
    c = (np.asarray(collection, dtype=np.float64) - discriminant.mean) @ discriminant.axes
    return np.linalg.norm(c - q, axis=1)
