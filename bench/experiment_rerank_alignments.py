"""How many SIFT-flow alignments does re-ranking need per candidate? A subset experiment.

The service's re-ranking (``siftflow_rerank``) aligns each candidate four ways: the query's
normalised strip against the candidate's strip and against it turned 180 degrees (a best view
may show a moulding upside down), both directions, keeping the better orientation each way.
At 0.065 s an alignment that is 64 alignments (about 3.5 s on 2 cores) for the 16 candidates
of one query, the reason a 10,000-shape SIFT-flow query misses 2 s.

This computes, on ``--per-class`` scans per class of the labelled set (default 4: 36 scans),
the three directed matrices the variants need (A[i, j] = flow(i -> j), B[i, j] = flow(i ->
flip j), C[i, j] = flow(flip i -> j)), and scores p@1, p@4 and mAP of:

* ``four``: the current rule, 0.5 (min(A, B)[q, c] + min(A, C)[c, q]);
* ``two-profile``: the orientation chosen first from the strips' row-mean profiles (the
  moulding's cross-section read across the strip: turned 180 degrees it reads backwards),
  then both directions of that orientation only;
* ``two-pixels``: the same, the orientation chosen by the strips' normalised correlation;
* ``one-profile``: the chosen orientation, one direction only (not symmetric);
* ``two-one-way``, ``two-as-seen``, ``one-as-seen``: both orientations one way; no turn both
  ways; no turn one way.

Then, for the adopted rule (``one-profile``), which prefilter keeps its quality when SIFT flow
re-ranks only the top M: the stored ``view_vector``, vectors of the normalised strips (the
better of the strip and its turn) at three sizes, D2 and the saliency histogram: p@4 for M
in 4 ... 24 against the exhaustive ranking.

Writes ``docs/bench/rerank_alignments.json``; the matrices are cached beside the set.

    python -m bench.experiment_rerank_alignments [--per-class 4]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bench.eval.dataset import DEFAULT_DATA_DIR, first_per_class, load_dataset
from bench.eval.methods import item_analysis
from bench.eval.metrics import retrieval_scores
from bench.eval_retrieval import reranked
from workers.geometry.retrieval import (
    descriptor_distances,
    normalised_view,
    strip_turned,
    view_vector,
)
from workers.geometry.siftflow import siftflow_distance

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench" / "rerank_alignments.json"


def directed(strips: list[np.ndarray]) -> dict[str, np.ndarray]:
    n = len(strips)
    turned = [s[::-1, ::-1] for s in strips]
    out = {key: np.zeros((n, n)) for key in "ABC"}
    for i in range(n):
        for j in range(n):
            if i != j:
                out["A"][i, j] = siftflow_distance(strips[i], strips[j])
                out["B"][i, j] = siftflow_distance(strips[i], turned[j])
                out["C"][i, j] = siftflow_distance(turned[i], strips[j])
    return out


def turn_choice(strips: list[np.ndarray]) -> np.ndarray:
    """(n, n) bool, from the service's own rule: turn candidate j for query i?"""
    n = len(strips)
    return np.array([[strip_turned(strips[i], strips[j]) for j in range(n)] for i in range(n)])


def _pixel_choice(strips: list[np.ndarray]) -> np.ndarray:
    def unit(x: np.ndarray) -> np.ndarray:
        x = x.astype(np.float64).ravel() - x.mean()
        return x / max(np.linalg.norm(x), 1e-12)

    flat = [unit(s) for s in strips]
    turned = [unit(s[::-1, ::-1]) for s in strips]
    n = len(strips)
    return np.array([[flat[i] @ turned[j] > flat[i] @ flat[j] for j in range(n)] for i in range(n)])


def _strip_vectors(strips: list[np.ndarray], width: int, height: int) -> np.ndarray:
    from PIL import Image

    def unit(strip: np.ndarray) -> np.ndarray:
        small = Image.fromarray(strip).resize((width, height), Image.Resampling.BILINEAR)
        x = np.asarray(small, dtype=np.float64).ravel()
        x -= x.mean()
        return x / max(float(np.linalg.norm(x)), 1e-12)

    plain = np.stack([unit(s) for s in strips])
    turned = np.stack([unit(s[::-1, ::-1]) for s in strips])
    return np.minimum(  # type: ignore[no-any-return]
        np.linalg.norm(plain[:, None] - plain[None], axis=2),
        np.linalg.norm(plain[:, None] - turned[None], axis=2),
    )


def _prefilter_sweep(
    chosen: list, strips: list[np.ndarray], energy: np.ndarray, labels: list[str]
) -> dict[str, dict[str, float]]:  # type: ignore[type-arg]
    analyses = [item_analysis(item) for item in chosen]
    stored = np.stack([view_vector(a.best_view) for a in analyses])
    d2 = np.stack([a.d2 for a in analyses])
    histograms = np.stack([a.saliency_histogram for a in analyses])
    coarse = {
        "view_vector": np.linalg.norm(stored[:, None] - stored[None], axis=2),
        "strip-40x8": _strip_vectors(strips, 40, 8),
        "strip-80x16": _strip_vectors(strips, 80, 16),
        "strip-120x24": _strip_vectors(strips, 120, 24),
        "d2": np.stack([descriptor_distances(row, d2, "d2") for row in d2]),
        "saliency-hist": np.stack(
            [descriptor_distances(row, histograms, "saliency-histogram") for row in histograms]
        ),
    }
    energy = energy.copy()
    np.fill_diagonal(energy, 0.0)
    out = {
        "exhaustive": {"all": round(float(retrieval_scores(energy, labels)["overall"]["p@4"]), 4)}
    }
    for name, distances in coarse.items():
        out[name] = {
            str(m): round(
                float(retrieval_scores(reranked(energy, distances, m), labels)["overall"]["p@4"]), 4
            )
            for m in (4, 8, 12, 16, 24)
        }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-class", type=int, default=4)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    args = parser.parse_args()
    chosen = first_per_class(load_dataset(args.data).items, args.per_class)
    labels = [item.pattern for item in chosen]
    strips = [normalised_view(item_analysis(item).best_view) for item in chosen]
    cache = args.data / "analysis" / f"experiment-alignments-{args.per_class}.npz"
    tick = time.perf_counter()
    if cache.is_file():
        with np.load(cache) as stored:
            m = {key: stored[key] for key in "ABC"}
    else:
        m = directed(strips)
        np.savez(cache, **m)
    seconds = time.perf_counter() - tick
    a, b, c = m["A"], m["B"], m["C"]
    variants = {
        "four": 0.5 * (np.minimum(a, b) + np.minimum(a, c).T),
        "two-one-way": np.minimum(a, b),  # both orientations, query -> candidate only
        "two-as-seen": 0.5 * (a + a.T),  # no turn, both directions
        "one-as-seen": a,
    }
    for name, turn in (("profile", turn_choice(strips)), ("pixels", _pixel_choice(strips))):
        # a turned candidate: flow(q -> flip c) and flow(flip c -> q)
        variants[f"two-{name}"] = 0.5 * (np.where(turn, b, a) + np.where(turn, c.T, a.T))
        variants[f"one-{name}"] = np.where(turn, b, a)
        variants[f"agree-{name}"] = turn == (b < a)  # the cheap choice = the energy's choice
    results = {}
    for name, d in variants.items():
        if name.startswith("agree"):
            off = ~np.eye(len(d), dtype=bool)
            results[name] = float(d[off].mean())
            continue
        d = d.copy()
        np.fill_diagonal(d, 0.0)
        overall = retrieval_scores(d, labels)["overall"]
        results[name] = {k: round(float(overall[k]), 4) for k in ("p@1", "p@4", "map")}
        print(f"{name:14s} {results[name]}")
    for name in ("agree-profile", "agree-pixels"):
        print(f"{name}: the cheap orientation agrees with the energy's on {results[name]:.1%}")
    prefilters = _prefilter_sweep(chosen, strips, variants["one-profile"], labels)
    for name, row in prefilters.items():
        print(f"prefilter {name:12s} p@4 by M {row}")
    record = {
        "scans": len(chosen),
        "per_class": args.per_class,
        "alignments_seconds": round(seconds, 1),
        "alignments_per_candidate": {"four": 4, "two-*": 2, "one-*": 1},
        "results": results,
        "prefilter_p@4_by_m": prefilters,
    }
    OUT.write_text(json.dumps(record, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
