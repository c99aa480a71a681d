"""Calibrated confidence for the neighbours' votes: a suggestion made at confidence c should be
right about c of the time (issue 17).

The raw vote share of :func:`workers.geometry.retrieval.vote_labels` is not calibrated: on the
labelled set a share of 0.5–0.7 was right 60–80 % of the time and a share of 0.8 or more
always (expected calibration error 0.085). A logistic map over four features of the vote
brings it to 0.039 on that set (leave one out) and to 0.030 for scans nothing was tuned on
queried against it (0.076 when the whole collection is another; docs/retrieval.md):

* the term's **share** of the vote;
* its **margin** over the best other term of the same facet (negative for a term that is not
  the top one);
* the **log distance of the nearest** labelled neighbour (a query far from everything is less
  sure, whatever the vote says);
* the **log ratio of the k-th nearest distance to the nearest** (a nearest neighbour that
  stands out from the rest is more telling than one of many at the same distance).

The maps are fitted by ``bench/fit_calibration.py`` on the labelled set and kept here as
constants, so a suggestion's confidence does not change with the collection it is made in.
Pure functions over arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from workers.geometry.retrieval import Vote

__all__ = [
    "APPEARANCE_PATTERNS",
    "FEATURES",
    "LogisticCalibration",
    "calibrate_votes",
    "expected_calibration_error",
    "fit_logistic",
    "vote_features",
]

FEATURES = ("share", "margin", "log nearest", "log kth / nearest")
#: Distances below this count as this (a scan's exact copy is at distance 0).
_DISTANCE_FLOOR = 1e-6


@dataclass(frozen=True)
class LogisticCalibration:
    """``confidence = 1 / (1 + exp(-(w · (x - mean) / scale + bias)))`` over the
    :data:`FEATURES` of a vote.

    ``fitted_on`` says which votes it was fitted on (kept with each suggestion it scores).

    References
    ----------
    .. [1] J. Platt, "Probabilistic Outputs for Support Vector Machines and Comparisons to
       Regularized Likelihood Methods", 1999: a logistic map from scores to probabilities.
    .. [2] C. Guo, G. Pleiss, Y. Sun and K. Weinberger, "On Calibration of Modern Neural
       Networks", ICML 2017: expected calibration error over equal-width bins.
    """

    mean: tuple[float, ...]
    scale: tuple[float, ...]
    weights: tuple[float, ...]
    bias: float
    fitted_on: str

    def confidence(self, features: np.ndarray) -> np.ndarray:
        """(n, 4) features -> (n,) confidences in (0, 1)."""
        x = (np.asarray(features, dtype=np.float64) - self.mean) / np.asarray(self.scale)
        z = np.clip(x @ np.asarray(self.weights) + self.bias, -40.0, 40.0)
        return 1.0 / (1.0 + np.exp(-z))


def vote_features(
    votes: Sequence[Vote],
    labels: Sequence[Sequence[str]],
    distances: Sequence[float] | np.ndarray,
    *,
    k: int = 5,
) -> np.ndarray:
    """The :data:`FEATURES` of each vote, (len(votes), 4).

    Parameters
    ----------
    votes : sequence of Vote
        One facet's vote, as :func:`~workers.geometry.retrieval.vote_labels` returns it.
    labels, distances : as given to ``vote_labels``
        Only neighbours carrying a label of the facet count for the distances.
    k : int
        The vote's k; the ratio uses the k-th nearest labelled neighbour (the farthest one
        there is when fewer are labelled).

    Raises
    ------
    ValueError
        If ``labels`` and ``distances`` differ in length.
    """
    if len(labels) != len(distances):
        raise ValueError("labels and distances must have the same length")
    if not votes:
        return np.zeros((0, len(FEATURES)))
    d = np.asarray(distances, dtype=np.float64)
    near = np.sort(d[[i for i, terms in enumerate(labels) if terms]])
    near = np.maximum(near[np.isfinite(near)], _DISTANCE_FLOOR)
    nearest = near[0] if len(near) else 1.0
    kth = near[min(k, len(near)) - 1] if len(near) else 1.0
    shares = np.array([vote.confidence for vote in votes])
    best_other = np.array([np.max(np.delete(shares, i), initial=0.0) for i in range(len(shares))])
    return np.column_stack(
        [
            shares,
            shares - best_other,
            np.full(len(shares), np.log(nearest)),
            np.full(len(shares), np.log(kth / nearest)),
        ]
    )


def calibrate_votes(
    votes: Sequence[Vote],
    labels: Sequence[Sequence[str]],
    distances: Sequence[float] | np.ndarray,
    calibration: LogisticCalibration,
    *,
    k: int = 5,
) -> list[Vote]:
    """The votes with ``confidence`` replaced by the calibrated one, most confident first
    (ties by term); the voters are kept."""
    scored = calibration.confidence(vote_features(votes, labels, distances, k=k))
    out = [vote._replace(confidence=float(c)) for vote, c in zip(votes, scored, strict=True)]
    return sorted(out, key=lambda vote: (-vote.confidence, vote.term))


def fit_logistic(
    features: np.ndarray, right: np.ndarray, *, penalty: float = 1.0, fitted_on: str = ""
) -> LogisticCalibration:
    """Fit a :class:`LogisticCalibration`: L2-penalised logistic regression of ``right``
    (1 where the vote's term was the truth) on standardised ``features``.

    Raises
    ------
    ValueError
        If the shapes disagree, there are fewer than 2 rows, or ``right`` is all one value.
    """
    x = np.asarray(features, dtype=np.float64)
    y = np.asarray(right, dtype=np.float64)
    if x.ndim != 2 or len(x) != len(y) or len(x) < 2:
        raise ValueError("features must be (n, f) with n ≥ 2 and one right/wrong per row")
    if y.min() == y.max():
        raise ValueError("right must hold both right and wrong votes")
    mean, scale = x.mean(axis=0), x.std(axis=0) + 1e-9
    design = np.c_[(x - mean) / scale, np.ones(len(x))]

    def loss(w: np.ndarray) -> float:
        z = design @ w
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + penalty * np.sum(w[:-1] ** 2))

    w = minimize(loss, np.zeros(design.shape[1]), method="BFGS").x
    return LogisticCalibration(
        tuple(float(v) for v in mean),
        tuple(float(v) for v in scale),
        tuple(float(v) for v in w[:-1]),
        float(w[-1]),
        fitted_on,
    )


def expected_calibration_error(
    confidence: np.ndarray, right: np.ndarray, *, bins: int = 10
) -> float:
    """Σ over equal-width bins of (share of votes in the bin) × |right rate − mean
    confidence| (the last bin includes 1)."""
    p = np.asarray(confidence, dtype=np.float64)
    y = np.asarray(right, dtype=np.float64)
    if len(p) == 0:
        return 0.0
    which = np.minimum((p * bins).astype(int), bins - 1)
    total = 0.0
    for b in range(bins):
        inside = which == b
        if inside.any():
            total += inside.mean() * abs(y[inside].mean() - p[inside].mean())
    return float(total)


#: Fitted by ``python bench/fit_calibration.py`` on the top pattern vote of each of the 108
#: labelled scans (``docs/bench/calibration.json``): ECE 0.039 leave one out and 0.030 for
#: the seed-7 scans queried against that collection (the raw share: 0.085 and 0.108).
APPEARANCE_PATTERNS = LogisticCalibration(
    mean=(0.805556, 0.677818, -1.25865, 0.461261),
    scale=(0.212273, 0.338598, 0.355668, 0.288342),
    weights=(0.93965, 0.765907, -0.402769, 0.933129),
    bias=3.60337,
    fitted_on="appearance pattern votes, k=5, bench/eval labelled set (108 scans)",
)
