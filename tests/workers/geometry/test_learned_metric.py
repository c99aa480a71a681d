"""The learned metric: Fisher discriminant axes of labelled descriptor vectors."""

from __future__ import annotations

import numpy as np
import pytest

from workers.geometry.learned_metric import (
    MIN_PER_PATTERN,
    discriminant_distances,
    fit_discriminant,
)


def clusters(seed: int = 0) -> tuple[np.ndarray, list[str]]:
    """Three patterns apart along one direction, buried in large noise along 20 others."""
    rng = np.random.default_rng(seed)
    centres = {"fret": 0.0, "dentil": 2.0, "rope": 4.0}
    rows, labels = [], []
    for name, centre in centres.items():
        for _ in range(12):
            x = rng.normal(0.0, 1.0, 21)
            x[0] = centre + rng.normal(0.0, 0.1)
            rows.append(x)
            labels.append(name)
    return np.array(rows), labels


def test_the_axes_find_the_separating_direction_under_noise() -> None:
    x, labels = clusters()
    metric = fit_discriminant(x, labels)
    assert metric is not None and metric.axes.shape == (21, 2)  # patterns - 1 axes
    first = metric.axes[:, 0] / np.linalg.norm(metric.axes[:, 0])
    assert abs(first[0]) > 0.9  # the noise directions barely count
    # every scan's nearest other scan carries its pattern along the axes, not in raw space
    hits_learned = hits_raw = 0
    for q in range(len(x)):
        learned = discriminant_distances(x[q], x, metric)
        raw = np.linalg.norm(x - x[q], axis=1)
        learned[q] = raw[q] = np.inf
        hits_learned += labels[int(np.argmin(learned))] == labels[q]
        hits_raw += labels[int(np.argmin(raw))] == labels[q]
    assert hits_learned == len(x) and hits_raw < 0.7 * len(x)


def test_new_scans_of_a_pattern_land_near_it() -> None:
    x, labels = clusters(1)
    metric = fit_discriminant(x, labels)
    assert metric is not None
    fresh, fresh_labels = clusters(2)  # scans the fit never saw
    right = sum(
        labels[int(np.argmin(discriminant_distances(row, x, metric)))] == truth
        for row, truth in zip(fresh, fresh_labels, strict=True)
    )
    assert right == len(fresh)


def test_too_few_labels_give_no_metric() -> None:
    x, labels = clusters()
    assert fit_discriminant(x[:12], labels[:12]) is None  # one pattern
    # a second pattern with fewer than MIN_PER_PATTERN scans does not count
    few = list(range(12)) + list(range(12, 12 + MIN_PER_PATTERN - 1))
    assert fit_discriminant(x[few], [labels[i] for i in few]) is None
    enough = list(range(12)) + list(range(12, 12 + MIN_PER_PATTERN))
    assert fit_discriminant(x[enough], [labels[i] for i in enough]) is not None


def test_more_dimensions_than_scans_and_identical_vectors_stay_finite() -> None:
    rng = np.random.default_rng(4)
    x = rng.normal(size=(6, 300))
    x[3:] = x[0]  # a pattern whose scans are all the same vector
    metric = fit_discriminant(x, ["a", "a", "a", "b", "b", "b"])
    assert metric is not None and np.all(np.isfinite(metric.axes))
    assert np.all(np.isfinite(discriminant_distances(x[0], x, metric)))


@pytest.mark.parametrize("shrinkage", [-0.1, 1.5])
def test_bad_arguments(shrinkage: float) -> None:
    x, labels = clusters()
    with pytest.raises(ValueError, match="shrinkage"):
        fit_discriminant(x, labels, shrinkage=shrinkage)
    with pytest.raises(ValueError, match="one label per row"):
        fit_discriminant(x, labels[:-1])
