"""Fit the calibration map of the enrichment's pattern votes and choose its threshold
(issue 17); the map's constants go into ``workers/geometry/calibration.py``.

Votes are made as the service makes them (``SimilarityService.enrich``): the enrichment
method's distances from each scan to every other scan of the labelled set, the 5 nearest
vote, and a query farther than the method's novelty distance from all of them gets no vote.
The map is fitted on each query's top term (right when it is the scan's pattern): that is
what gets suggested (fitted on every term instead, the top votes' ECE was 0.050 leave one out
and 0.063 on the untuned set against itself).

Reported, all in one run:

* ECE of the raw share and of the map over the *top* votes (what is suggested) and over all
  votes, leave one out on the labelled set (the map refitted without the query) and fitted on
  the labelled set then applied to a set nothing was tuned on (``--untuned``): its scans
  queried against the labelled collection (a new upload) and against each other;
* the reliability table of the map's confidence, and per threshold the share of scans that
  get a pattern and the share of those that are right, on both sets;
* the smallest threshold (step 0.05) keeping ≥ 95 % right among suggested leave one out.

    python -m bench.eval build --data /work/eval-untuned --seed 7
    python bench/fit_calibration.py --untuned /work/eval-untuned --json docs/bench/calibration.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.eval.dataset import load_dataset  # noqa: E402
from bench.eval.methods import item_analysis  # noqa: E402
from workers.geometry.calibration import (  # noqa: E402
    expected_calibration_error,
    fit_logistic,
    vote_features,
)
from workers.geometry.retrieval import vote_labels  # noqa: E402
from workers.geometry.retrieval_methods import ENRICHMENT_METHOD, METHODS  # noqa: E402

K_VOTE = 5
RIGHT_AMONG_SUGGESTED = 0.95
THRESHOLDS = np.round(np.arange(0.5, 0.951, 0.05), 2)


def vectors_of(data: Path | None) -> tuple[np.ndarray, list[str]]:
    """The enrichment method's stored vector of each scan of the set, and its pattern."""
    items = list((load_dataset(data) if data else load_dataset()).items)
    key = METHODS[ENRICHMENT_METHOD].descriptor
    return np.array([item_analysis(i).descriptors[key] for i in items]), [i.pattern for i in items]


def samples(
    queries: np.ndarray, truth: list[str], collection: np.ndarray, labels: list[str]
) -> list[dict]:
    """Per query: its votes' features, which are right, and whether it is novel (a query
    that is a row of the collection, same index, does not vote for itself)."""
    ranking = METHODS[ENRICHMENT_METHOD]
    rows = np.array([ranking.distance(v, collection) for v in queries], dtype=np.float64)
    if queries is collection:
        np.fill_diagonal(rows, np.inf)
    voters = [[label] for label in labels]
    out = []
    for q, row in enumerate(rows):
        votes = vote_labels(voters, row, k=K_VOTE)
        out.append(
            {
                "features": vote_features(votes, voters, row, k=K_VOTE),
                "right": np.array([v.term == truth[q] for v in votes], dtype=float),
                "novel": ranking.novelty_distance is not None
                and float(row.min()) > ranking.novelty_distance,
            }
        )
    return out


def stacked(queries: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """Each query's top term: its features and whether it is right."""
    return (
        np.vstack([q["features"][:1] for q in queries]),
        np.array([q["right"][0] for q in queries]),
    )


def scored(queries: list[dict], confidences: list[np.ndarray]) -> dict:
    """ECE (top votes, all votes), the reliability table and the threshold table."""
    pairs = list(zip(queries, confidences, strict=True))
    # the top vote is what the service would suggest; a novel query gets nothing
    top_c = np.array([0.0 if q["novel"] else float(c.max()) for q, c in pairs])
    top_r = np.array([q["right"][int(np.argmax(c))] for q, c in pairs])
    all_c = np.concatenate(confidences)
    all_r = np.concatenate([q["right"] for q in queries])
    bins = []
    for low in np.arange(0.0, 1.0, 0.1):
        inside = (top_c >= low) & ((top_c < low + 0.1) | (low >= 0.85))
        if inside.any():
            bins.append(
                {"bin": [round(low, 1), round(low + 0.1, 1)], "count": int(inside.sum()),
                 "confidence": float(top_c[inside].mean()),
                 "right": float(top_r[inside].mean())}
            )  # fmt: skip
    thresholds = []
    for t in THRESHOLDS:
        kept = top_c >= t
        thresholds.append(
            {"threshold": float(t), "suggested": float(kept.mean()),
             "right_among_suggested": float(top_r[kept].mean()) if kept.any() else None}
        )  # fmt: skip
    return {
        "ece_top": expected_calibration_error(top_c, top_r),
        "ece_all": expected_calibration_error(all_c, all_r),
        "reliability": bins,
        "thresholds": thresholds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--untuned", type=Path, required=True)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    x, labels = vectors_of(None)
    ox, olabels = vectors_of(args.untuned)
    labelled = samples(x, labels, x, labels)
    sets = {
        "untuned queries, labelled collection": samples(ox, olabels, x, labels),
        "untuned, against itself": samples(ox, olabels, ox, olabels),
    }

    calibration = fit_logistic(
        *stacked(labelled),
        fitted_on=f"{ENRICHMENT_METHOD} pattern votes, k={K_VOTE}, bench/eval labelled set "
        f"({len(labelled)} scans)",
    )
    leave_one_out = []
    for q in range(len(labelled)):
        others = fit_logistic(*stacked(labelled[:q] + labelled[q + 1 :]))
        leave_one_out.append(others.confidence(labelled[q]["features"]))
    record: dict = {
        "calibration": calibration.__dict__,
        "raw share": {
            name: scored(queries, [q["features"][:, 0] for q in queries])
            for name, queries in {"labelled": labelled, **sets}.items()
        },
        "calibrated": {
            "labelled, leave one out": scored(labelled, leave_one_out),
            "labelled, fitted on all (in-sample)": scored(
                labelled, [calibration.confidence(q["features"]) for q in labelled]
            ),
            **{
                name: scored(queries, [calibration.confidence(q["features"]) for q in queries])
                for name, queries in sets.items()
            },
        },
    }
    loo = record["calibrated"]["labelled, leave one out"]["thresholds"]
    enough = [
        row["threshold"] for row in loo
        if (row["right_among_suggested"] or 0.0) >= RIGHT_AMONG_SUGGESTED
    ]  # fmt: skip
    record["chosen_threshold"] = min(enough) if enough else None

    for kind in ("raw share", "calibrated"):
        for name, table in record[kind].items():
            print(f"{kind:10} {name:38} ECE top {table['ece_top']:.3f}  all {table['ece_all']:.3f}")

    def cell(row: dict) -> str:
        right = row["right_among_suggested"]
        return f"{row['suggested']:.3f} / {'-' if right is None else f'{right:.3f}'}"

    print("\nsuggested / right among suggested, by threshold:")
    print(f"| threshold | labelled, leave one out | {' | '.join(sets)} |")
    print("|---|---|" + "---|" * len(sets))
    others = [record["calibrated"][name]["thresholds"] for name in sets]
    for i, row in enumerate(loo):
        print(
            f"| {row['threshold']:.2f} | {cell(row)} | {' | '.join(cell(o[i]) for o in others)} |"
        )
    print(f"\nchosen threshold: {record['chosen_threshold']}")
    print("\nAPPEARANCE_PATTERNS = LogisticCalibration(")
    for field in ("mean", "scale", "weights"):
        print(f"    {field}=({', '.join(f'{v:.6g}' for v in getattr(calibration, field))}),")
    print(f"    bias={calibration.bias:.6g},\n    fitted_on={calibration.fitted_on!r},\n)")
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
