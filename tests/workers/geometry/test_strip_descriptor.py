"""The pooled dense SIFT of the normalised best view (workers.geometry.strip_descriptor)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from workers.geometry.strip_descriptor import (
    BANDS,
    strip_sift,
    strip_sift_distances,
    turned,
)


def _frieze(repeats: int, motif: str, *, size: int = 256, roll: float = 0.0) -> np.ndarray:
    """A lit moulding seen from the front: a bright band with a row of motifs, on black."""
    period = 24
    width, height = repeats * period, 40
    band = np.full((height, width), 150.0)
    band[:6] = 220  # a fillet along the top
    y, x = np.mgrid[0:height, 0:width]
    phase = (x % period) - period / 2
    if motif == "beads":
        band[((phase / 8) ** 2 + ((y - 24) / 8) ** 2) < 1] = 240
    else:  # vertical bars, as dentils
        band[(np.abs(phase) < 5) & (y > 12)] = 60
    view = np.zeros((size, size), dtype=np.uint8)
    scale = min((size - 16) / width, 1.0)
    small = Image.fromarray(band.astype(np.uint8)).resize(
        (max(8, int(width * scale)), max(8, int(height * scale)))
    )
    top, left = (size - small.height) // 2, (size - small.width) // 2
    view[top : top + small.height, left : left + small.width] = np.asarray(small)
    return np.asarray(Image.fromarray(view).rotate(roll, resample=Image.Resampling.BILINEAR))


def test_a_unit_vector_of_four_bands() -> None:
    v = strip_sift(_frieze(6, "beads"))
    assert v.shape == (BANDS * 64,) and v.dtype == np.float64
    assert np.linalg.norm(v) == pytest.approx(1.0)
    assert (strip_sift(np.zeros((64, 64), dtype=np.uint8)) == 0).all()


def test_the_number_of_motifs_and_the_roll_matter_less_than_the_motif() -> None:
    beads = strip_sift(_frieze(6, "beads"))
    more_beads = strip_sift(_frieze(9, "beads"))
    rolled_beads = strip_sift(_frieze(6, "beads", roll=25.0))
    bars = strip_sift(_frieze(6, "bars"))
    d = strip_sift_distances(beads, np.stack([more_beads, rolled_beads, bars]))
    assert d[0] < d[2] and d[1] < d[2]


def test_turning_the_view_is_read_off_the_vector() -> None:
    view = _frieze(6, "beads")
    v = strip_sift(view)
    np.testing.assert_array_equal(turned(turned(v)), v)
    upside_down = strip_sift(np.ascontiguousarray(view[::-1, ::-1]))
    assert np.linalg.norm(turned(v) - upside_down) < 0.1
    # so the distance does not care which way up the moulding lies
    assert strip_sift_distances(v, upside_down[None])[0] < 0.1
    assert strip_sift_distances(v, upside_down[None])[0] < np.linalg.norm(v - upside_down)


def test_appearance_adds_the_weighted_saliency_histogram_distance() -> None:
    from workers.geometry.retrieval import emd_distances
    from workers.geometry.strip_descriptor import SALIENCY_WEIGHT, appearance_distances

    views = [_frieze(6, "beads"), _frieze(6, "bars")]
    histograms = np.array([[0.5, 0.3, 0.2, 0.0], [0.1, 0.2, 0.3, 0.4]])
    vectors = np.array(
        [np.concatenate([strip_sift(v), h]) for v, h in zip(views, histograms, strict=True)]
    )
    got = appearance_distances(vectors[0], vectors)
    split = BANDS * 64
    expected = strip_sift_distances(vectors[0, :split], vectors[:, :split])
    expected += SALIENCY_WEIGHT * emd_distances(histograms[0], histograms)
    np.testing.assert_allclose(got, expected)
    assert got[0] == pytest.approx(0.0, abs=1e-12) and got[1] > 0
