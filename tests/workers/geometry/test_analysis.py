"""The analysis chain on shapes at the edges of what the saliency can say."""

from __future__ import annotations

import numpy as np

from synthetic.sheets import jittered_sheet
from workers.geometry.analysis import analyse_mesh


def test_a_flat_plate_is_analysed_with_nothing_salient() -> None:
    # the diffusion reading is exactly zero on a plane; the analysis must not fail on it
    v, f = jittered_sheet(30)
    out = analyse_mesh(v * 100.0, f, viewpoints=24)
    assert out.summary["saliency"]["reading"] == "diffusion"
    assert out.summary["saliency"]["max"] == 0.0
    histogram = np.asarray(out.summary["descriptors"]["saliency_histogram"])
    assert histogram[0] == 1.0 and histogram[1:].sum() == 0.0
    assert out.files["saliency.png"][0].startswith(b"\x89PNG")
