"""The calibration map of the neighbours' votes (issue 17)."""

from __future__ import annotations

import numpy as np
import pytest

from workers.geometry.calibration import (
    APPEARANCE_PATTERNS,
    FEATURES,
    LogisticCalibration,
    calibrate_votes,
    expected_calibration_error,
    fit_logistic,
    vote_features,
)
from workers.geometry.retrieval import vote_labels
from workers.geometry.retrieval_methods import ENRICHMENT_METHOD, METHODS


def test_features_of_a_vote() -> None:
    labels = [["fret"], [], ["fret"], ["dentil"], ["fret"], ["dentil"], ["leaf"]]
    distances = np.array([0.2, 0.01, 0.4, 0.3, 0.5, 0.6, 0.9])
    votes = vote_labels(labels, distances, k=5)
    x = vote_features(votes, labels, distances, k=5)
    assert x.shape == (len(votes), len(FEATURES))
    shares = {v.term: v.confidence for v in votes}
    top = votes[0].term
    assert top == "fret" and x[0, 0] == pytest.approx(shares["fret"])
    assert x[0, 1] == pytest.approx(shares["fret"] - shares["dentil"])  # margin over the next
    assert (x[1:, 1] < 0).all()  # a term that is not the top one is behind it
    # the unlabelled scan at 0.01 is not a neighbour: the nearest labelled one is at 0.2,
    # the 5th nearest labelled at 0.6
    assert np.allclose(x[:, 2], np.log(0.2)) and np.allclose(x[:, 3], np.log(0.6 / 0.2))


def test_features_with_few_neighbours_and_bad_input() -> None:
    labels = [["fret"], ["fret"]]
    distances = np.array([0.0, np.inf])  # an exact copy, and one that was never compared
    x = vote_features(vote_labels(labels, distances, k=5), labels, distances, k=5)
    assert np.isfinite(x).all() and x[0, 0] == pytest.approx(1.0) and x[0, 3] == 0.0
    assert vote_features([], [], []).shape == (0, len(FEATURES))
    with pytest.raises(ValueError, match="same length"):
        vote_features(vote_labels(labels, distances), labels, distances[:1])


def test_the_fit_calibrates_a_miscalibrated_score() -> None:
    """Scores whose truth rate is a steep function of them: the raw score is far from
    calibrated, the fitted map is close on samples it was not fitted on."""
    rng = np.random.default_rng(3)

    def draw(n: int) -> tuple[np.ndarray, np.ndarray]:
        score = rng.uniform(0.2, 1.0, n)
        truth = 1.0 / (1.0 + np.exp(-12.0 * (score - 0.55)))
        features = np.column_stack([score, score - 0.5, rng.normal(size=n), rng.normal(size=n)])
        return features, (rng.uniform(size=n) < truth).astype(float)

    x, y = draw(4000)
    fitted = fit_logistic(x, y, fitted_on="test")
    fresh_x, fresh_y = draw(4000)
    calibrated = expected_calibration_error(fitted.confidence(fresh_x), fresh_y)
    raw = expected_calibration_error(fresh_x[:, 0], fresh_y)
    assert calibrated < 0.03 < 0.08 < raw
    assert fitted.weights[0] + fitted.weights[1] > 0  # more share, more confidence
    assert abs(fitted.weights[2]) < 0.2 * abs(fitted.weights[0] + fitted.weights[1])  # noise
    c = fitted.confidence(fresh_x)
    assert ((c > 0) & (c < 1)).all()


def test_fit_refuses_what_it_cannot_fit() -> None:
    x = np.zeros((3, 4))
    with pytest.raises(ValueError, match="both right and wrong"):
        fit_logistic(x, np.ones(3))
    with pytest.raises(ValueError, match="one right/wrong per row"):
        fit_logistic(x, np.array([0.0, 1.0]))


def test_expected_calibration_error() -> None:
    assert expected_calibration_error(np.full(10, 0.7), np.array([1.0] * 7 + [0.0] * 3)) == (
        pytest.approx(0.0)
    )
    assert expected_calibration_error(np.full(4, 0.5), np.ones(4)) == pytest.approx(0.5)
    # confidence 1.0 falls in the last bin, not past it
    assert expected_calibration_error(np.array([1.0, 1.0]), np.array([1.0, 0.0])) == (
        pytest.approx(0.5)
    )
    assert expected_calibration_error(np.zeros(0), np.zeros(0)) == 0.0


def test_calibrated_votes_keep_their_voters_and_order() -> None:
    labels = [["fret"], ["dentil"], ["fret"], ["dentil"], ["fret"]]
    distances = np.array([0.1, 0.2, 0.3, 0.4, 0.5])
    votes = vote_labels(labels, distances, k=5)
    # a map that trusts the share backwards reverses the order; voters stay with their term
    backwards = LogisticCalibration((0.0,) * 4, (1.0,) * 4, (-5.0, 0.0, 0.0, 0.0), 0.0, "")
    out = calibrate_votes(votes, labels, distances, backwards, k=5)
    assert [v.term for v in out] == [v.term for v in reversed(votes)]
    assert {v.term: v.voters for v in out} == {v.term: v.voters for v in votes}


def test_the_shipped_map_is_registered_and_sensible() -> None:
    """The enrichment's pattern votes are scored by the fitted map: a unanimous vote from a
    near neighbour is confident, a split vote from far away is not."""
    assert METHODS[ENRICHMENT_METHOD].calibrations["patterns"] is APPEARANCE_PATTERNS
    assert APPEARANCE_PATTERNS.fitted_on.startswith(ENRICHMENT_METHOD)
    unanimous = np.array([[1.0, 1.0, np.log(0.3), np.log(1.3)]])
    split = np.array([[0.45, 0.05, np.log(0.7), np.log(1.05)]])
    assert APPEARANCE_PATTERNS.confidence(unanimous)[0] > 0.9
    assert APPEARANCE_PATTERNS.confidence(split)[0] < 0.5
