"""Experiment (issue 17): can a calibration map make the enrichment's confidence mean what it
says (ECE ≤ 0.05)? Not shipped; figures in ``docs/retrieval.md``.

Per query, from appearance's 5 nearest labelled scans: the top pattern's vote share, its
margin over the second, the log distance of the nearest, and the log ratio of the 5th
nearest distance to the nearest. An L2-regularised logistic regression on feature subsets
predicts "the top vote is right". It is scored by 10-bin ECE: leave one out on the labelled
set (fitted on the other 107), and fitted on the whole labelled set then applied to the seed-7
scans queried against it. The novelty rule is left out here (no query is zeroed).

    python bench/experiment_calibration.py --untuned /work/eval-untuned
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.eval.dataset import load_dataset  # noqa: E402
from bench.eval.methods import item_analysis  # noqa: E402
from workers.geometry.retrieval import vote_labels  # noqa: E402
from workers.geometry.retrieval_methods import ENRICHMENT_METHOD, METHODS  # noqa: E402

FEATURES = ("share", "margin", "log nearest", "log 5th / nearest")
SUBSETS = ([0], [0, 1], [0, 2], [0, 3], [0, 1, 2], [0, 1, 2, 3])


def vectors(data: Path | None) -> tuple[np.ndarray, list[str]]:
    items = list((load_dataset(data) if data else load_dataset()).items)
    key = METHODS[ENRICHMENT_METHOD].descriptor
    return np.array([item_analysis(i).descriptors[key] for i in items]), [i.pattern for i in items]


def features(rows: np.ndarray, truth: list[str], labels: list[str], leave_out: bool):
    out, right = [], []
    for q, row in enumerate(rows):
        row = row.copy()
        if leave_out:
            row[q] = np.inf
        votes = vote_labels([[label] for label in labels], row, k=5)
        near = np.sort(row)
        second = votes[1].confidence if len(votes) > 1 else 0.0
        out.append(
            [
                votes[0].confidence,
                votes[0].confidence - second,
                np.log(near[0] + 1e-6),
                np.log(near[4] / max(near[0], 1e-9)),
            ]
        )
        right.append(votes[0].term == truth[q])
    return np.array(out), np.array(right, dtype=float)


def ece(p: np.ndarray, y: np.ndarray, bins: int = 10) -> float:
    total = 0.0
    for low in np.linspace(0.0, 1.0, bins + 1)[:-1]:
        inside = (p >= low) & ((p < low + 1.0 / bins) | (low >= 1.0 - 1.5 / bins))
        if inside.any():
            total += inside.mean() * abs(y[inside].mean() - p[inside].mean())
    return float(total)


def fit(x: np.ndarray, y: np.ndarray, cols: list[int], penalty: float = 1.0):
    mean, scale = x[:, cols].mean(axis=0), x[:, cols].std(axis=0) + 1e-9
    design = np.c_[(x[:, cols] - mean) / scale, np.ones(len(x))]

    def loss(w: np.ndarray) -> float:
        z = design @ w
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + penalty * np.sum(w[:-1] ** 2))

    w = minimize(loss, np.zeros(design.shape[1])).x

    def predict(g: np.ndarray) -> np.ndarray:
        z = np.c_[(g[:, cols] - mean) / scale, np.ones(len(g))] @ w
        return 1.0 / (1.0 + np.exp(-z))

    return predict


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--untuned", type=Path, required=True)
    args = parser.parse_args()
    x, labels = vectors(None)
    ox, olabels = vectors(args.untuned)
    distance = METHODS[ENRICHMENT_METHOD].distance
    f, y = features(np.array([distance(v, x) for v in x]), labels, labels, True)
    of, oy = features(np.array([distance(v, x) for v in ox]), olabels, labels, False)
    print(f"raw vote share: ECE labelled {ece(f[:, 0], y):.3f}, seed 7 {ece(of[:, 0], oy):.3f}")
    print(
        "| features | ECE, leave one out | ECE, seed 7 | suggested / right at 0.6 (labelled) "
        "| (seed 7) |"
    )
    print("|---|---|---|---|---|")
    for cols in SUBSETS:
        loo = np.array([fit(np.delete(f, q, 0), np.delete(y, q), cols)(f[q : q + 1])[0]
                        for q in range(len(f))])  # fmt: skip
        other = fit(f, y, cols)(of)
        names = ", ".join(FEATURES[c] for c in cols)
        print(
            f"| {names} | {ece(loo, y):.3f} | {ece(other, oy):.3f} "
            f"| {(loo >= 0.6).mean():.3f} / {y[loo >= 0.6].mean():.3f} "
            f"| {(other >= 0.6).mean():.3f} / {oy[other >= 0.6].mean():.3f} |"
        )


if __name__ == "__main__":
    main()
