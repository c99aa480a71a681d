"""Does normalising the best views help SIFT flow? A subset experiment on the labelled set.

For ``--per-class`` scans of each class (default 4: 36 scans, 1,260 ordered pairs), SIFT
flow aligns every ordered pair of (a) the best views as the product stores them, down to
128 x 128 (the current method), and (b) ``normalised_view`` strips (axis horizontal, the
moulding's height fixed, a centred strip), taking the better of the strip and the strip
turned 180 degrees (a best view may show the moulding upside down). Prints p@1, p@4 and
mAP of both on the subset, and for each the same figures when SIFT flow re-ranks only the
prefilter's top M (the service's ``similarity_prefilter``; prefilter: ``view_vector`` L2
on the stored view) against the exhaustive ranking; writes
``docs/bench/view_normalisation.json``. Alignments are cached beside the set.

    python -m bench.experiment_view_normalisation [--per-class 4]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bench.eval.dataset import DEFAULT_DATA_DIR, first_per_class, load_dataset
from bench.eval.methods import best_view_image, item_analysis
from bench.eval.metrics import retrieval_scores
from bench.eval_retrieval import reranked
from workers.geometry.retrieval import normalised_view, view_vector
from workers.geometry.siftflow import siftflow_distance

OUT = Path(__file__).resolve().parents[1] / "docs" / "bench" / "view_normalisation.json"


def matrix(images: list[np.ndarray], *, flips: bool) -> np.ndarray:
    n = len(images)
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            d[i, j] = siftflow_distance(images[i], images[j])
            if flips:
                d[i, j] = min(d[i, j], siftflow_distance(images[i], images[j][::-1, ::-1]))
    return (d + d.T) / 2


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-class", type=int, default=4)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    args = parser.parse_args()
    chosen = first_per_class(load_dataset(args.data).items, args.per_class)
    labels = [item.pattern for item in chosen]
    vectors = np.stack([view_vector(item_analysis(item).best_view) for item in chosen])
    coarse = np.linalg.norm(vectors[:, None, :] - vectors[None, :, :], axis=2)
    results = {}
    for name, images, flips in (
        ("stored-128", [best_view_image(item, 128) for item in chosen], False),
        (
            "normalised",
            [normalised_view(item_analysis(item).best_view) for item in chosen],
            True,
        ),
    ):
        tick = time.perf_counter()
        cache = args.data / "analysis" / f"experiment-{name}-{args.per_class}.npy"
        if cache.is_file():
            d = np.load(cache)
        else:
            d = matrix(images, flips=flips)
            np.save(cache, d)
        scores = retrieval_scores(d, labels)["overall"]
        sweep = {}
        for m in (2, 4, 8, 12, 16, 24):
            by_m = retrieval_scores(reranked(d, coarse, m), labels)["overall"]
            sweep[m] = {f: by_m[f] for f in ("p@1", "p@4", "map")}
        results[name] = {
            **{f: scores[f] for f in ("p@1", "p@4", "map")},
            "seconds": time.perf_counter() - tick,
            "rerank_top_m": sweep,
        }
        print(name, json.dumps(results[name]))
    OUT.write_text(
        json.dumps({"items": len(chosen), "per_class": args.per_class, **results}, indent=1)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
