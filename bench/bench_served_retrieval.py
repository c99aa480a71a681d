"""Retrieval and pattern suggestions as the service serves them, on the labelled set (issue 17).

Every method is ranked by the functions ``SimilarityService.rank`` calls: the registry's
distance on each scan's stored descriptor (``workers.geometry.retrieval_methods``) and, for
``siftflow``, its prefilter's ``--prefilter`` nearest (the service's default 32) re-ranked by
``siftflow_rerank`` (what the in-API re-ranker runs); not through the database (the
10,000-shape run of ``bench/bench_retrieval_scale.py`` covers that path). Leave one out over
the 108 scans of ``bench/eval`` (9 patterns; moulds, bucks and mouldings, varied in size,
repeats, phase, noise, paint and pose; analysed by ``analyse_mesh`` as an upload is).

Reported per method: p@1, p@4, mAP; enrichment (the top pattern of ``vote_labels`` over the 5
nearest, as the service suggests, scored by the method's calibration map where it has one)
with its reliability table and expected calibration error;
per-class p@4; and the three real scans of ``tests/data/real`` (a bust, a head, a lion: no
pattern applies) as queries, with the confidence of the pattern they would be offered.

    python bench/bench_served_retrieval.py --json docs/bench/served_retrieval.json [--prefilter 32]
    python -m bench.eval build --data /tmp/untuned --seed 7     # a set nothing was tuned on
    python bench/bench_served_retrieval.py --data /tmp/untuned --methods appearance strip-sift
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.eval.dataset import load_dataset  # noqa: E402
from bench.eval.methods import ANALYSIS_SETTINGS, item_analysis  # noqa: E402
from bench.eval.metrics import retrieval_scores  # noqa: E402
from service.settings import Settings  # noqa: E402
from tests.support.real_data import DEMOSTHENES, LAURANA, LION  # noqa: E402
from workers.geometry.analysis import analyse_mesh  # noqa: E402
from workers.geometry.calibration import calibrate_votes  # noqa: E402
from workers.geometry.learned_metric import discriminant_distances, fit_discriminant  # noqa: E402
from workers.geometry.mesh_io import format_from_filename, load_mesh  # noqa: E402
from workers.geometry.retrieval import Vote, siftflow_rerank, vote_labels  # noqa: E402
from workers.geometry.retrieval_methods import METHODS  # noqa: E402

K_VOTE = 5
THRESHOLD = Settings.model_fields["enrichment_threshold"].default  # the service's
BINS = np.linspace(0.0, 1.0, 11)


def served_distances(
    method: str,
    vectors: np.ndarray,
    views: list[np.ndarray],
    prefilter: int,
    labels: list[str] | None = None,
) -> np.ndarray:
    """(n, n) distances, row q as the service ranks the collection for query q (itself
    left out); +inf for candidates a re-ranking method never aligned. A learning method is
    fitted on the other scans' ``labels``, as the service leaves the query's own out."""
    ranking = METHODS[method]
    n = len(vectors)
    out = np.full((n, n), np.inf)
    for q in range(n):
        others = np.array([j for j in range(n) if j != q])
        if ranking.learns and labels is not None:
            metric = fit_discriminant(vectors[others], [labels[j] for j in others])
            if metric is not None:
                out[q, others] = discriminant_distances(vectors[q], vectors[others], metric)
                continue
        coarse = ranking.distance(vectors[q], vectors[others])
        if not ranking.reranks:
            out[q, others] = coarse
            continue
        keep = others[np.argsort(coarse, kind="stable")[:prefilter]]
        out[q, keep] = siftflow_rerank(views[q], [views[j] for j in keep])
    return out


def facet_vote(method: str, labels: list[str], distances: np.ndarray) -> list[Vote]:
    """The pattern vote as ``SimilarityService.enrich`` makes it: the K_VOTE nearest, scored
    by the method's pattern calibration where it has one."""
    facet_labels = [[label] for label in labels]
    votes = vote_labels(facet_labels, distances, k=K_VOTE)
    calibration = METHODS[method].calibrations.get("patterns")
    if calibration is None:
        return votes
    return calibrate_votes(votes, facet_labels, distances, calibration, k=K_VOTE)


def suggestions(
    method: str, distances: np.ndarray, labels: list[str], novelty: float | None
) -> list[tuple[str, float, bool]]:
    """(suggested pattern, confidence, right?) per query, from its K_VOTE nearest; confidence
    0 when the query is farther than the method's novelty distance from every other scan
    (the service then suggests nothing)."""
    out = []
    for q in range(len(labels)):
        row = distances[q].copy()
        row[q] = np.inf
        votes = facet_vote(method, labels, row)
        novel = novelty is not None and float(row.min()) > novelty
        out.append(
            (votes[0].term, 0.0 if novel else votes[0].confidence, votes[0].term == labels[q])
        )
    return out


def reliability(made: list[tuple[str, float, bool]]) -> dict:
    """Accuracy per confidence bin, and the expected calibration error."""
    confidence = np.array([c for _, c, _ in made])
    right = np.array([r for _, _, r in made], dtype=float)
    rows, ece = [], 0.0
    for low, high in zip(BINS[:-1], BINS[1:], strict=True):
        inside = (confidence >= low) & ((confidence < high) | (high == 1.0))
        if not inside.any():
            continue
        accuracy, mean = float(right[inside].mean()), float(confidence[inside].mean())
        ece += inside.mean() * abs(accuracy - mean)
        rows.append(
            {"bin": [float(low), float(high)], "count": int(inside.sum()),
             "confidence": mean, "accuracy": accuracy}
        )  # fmt: skip
    return {"bins": rows, "ece": float(ece)}


def at_threshold(made: list[tuple[str, float, bool]], threshold: float) -> dict:
    kept = [r for _, c, r in made if c >= threshold]
    return {
        "threshold": threshold,
        "suggested": len(kept) / len(made),
        "right_among_suggested": (sum(kept) / len(kept)) if kept else None,
    }


def analysed_real_scans() -> dict[str, tuple[dict, np.ndarray]]:
    """Descriptors and best view of each real non-ornament scan, analysed as the set is."""
    out = {}
    for path in (LAURANA, LION, DEMOSTHENES):
        loaded = load_mesh(path, format_from_filename(path.name))
        analysis = analyse_mesh(loaded.vertices, loaded.faces, **ANALYSIS_SETTINGS)
        with Image.open(io.BytesIO(analysis.files["best-view.png"][0])) as image:
            best = np.asarray(image.convert("L"), dtype=np.uint8)
        out[path.stem] = (analysis.summary["descriptors"], best)
    return out


def real_queries(
    method: str, vectors: np.ndarray, views: list[np.ndarray], labels: list[str], prefilter: int,
    real: dict[str, tuple[dict, np.ndarray]],
) -> dict:  # fmt: skip
    """The pattern each real non-ornament scan would be offered, and its confidence."""
    ranking = METHODS[method]
    out = {}
    for name, (descriptors, best) in real.items():
        query = np.asarray(descriptors[ranking.descriptor])
        coarse = ranking.distance(query, vectors)
        metric = fit_discriminant(vectors, labels) if ranking.learns else None
        if metric is not None:
            coarse = discriminant_distances(query, vectors, metric)
        if ranking.reranks:
            keep = np.argsort(coarse, kind="stable")[:prefilter]
            distances = np.full(len(vectors), np.inf)
            distances[keep] = siftflow_rerank(best, [views[j] for j in keep])
        else:
            distances = coarse
        vote = facet_vote(method, labels, distances)[0]
        novel = ranking.novelty_distance is not None and distances.min() > ranking.novelty_distance
        out[name] = {
            "pattern": vote.term,
            "confidence": vote.confidence,
            "nearest_distance": float(distances.min()),
            "suggested": bool(not novel and vote.confidence >= THRESHOLD),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--prefilter", type=int, default=32)
    parser.add_argument("--methods", nargs="*", default=list(METHODS))
    parser.add_argument("--json", type=Path)
    parser.add_argument(
        "--data",
        type=Path,
        help="another labelled set (python -m bench.eval build --data D --seed S)",
    )
    args = parser.parse_args()
    items = list((load_dataset(args.data) if args.data else load_dataset()).items)
    labels = [item.pattern for item in items]
    analyses = [item_analysis(item) for item in items]
    views = [a.best_view for a in analyses]
    real_scans = analysed_real_scans()
    record: dict = {
        "data": str(args.data or "bench/eval/data"),
        "items": len(items),
        "prefilter": args.prefilter,
        "methods": {},
    }
    print(
        f"| method | p@1 | p@4 | mAP | top vote right | ECE | suggested at {THRESHOLD} "
        "| right among suggested | real scans (pattern, confidence, suggested?) | s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for method in args.methods:
        key = METHODS[method].descriptor
        vectors = np.array([a.descriptors[key] for a in analyses], dtype=np.float64)
        tick = time.perf_counter()
        distances = served_distances(method, vectors, views, args.prefilter, labels)
        seconds = time.perf_counter() - tick
        scores = retrieval_scores(distances, labels)
        made = suggestions(method, distances, labels, METHODS[method].novelty_distance)
        table = reliability(made)
        real = real_queries(method, vectors, views, labels, args.prefilter, real_scans)
        record["methods"][method] = {
            "overall": scores["overall"],
            "per_class": scores["per_class"],
            "enrichment": sum(r for _, _, r in made) / len(made),
            "reliability": table,
            "thresholds": [at_threshold(made, t) for t in (0.5, 0.6, 0.7, 0.8, 0.9)],
            "at_service_threshold": at_threshold(made, THRESHOLD),
            "real_scans": real,
            "seconds": seconds,
        }
        o = scores["overall"]
        shown = ", ".join(
            f"{v['pattern']} {v['confidence']:.2f} {'yes' if v['suggested'] else 'no'}"
            for v in real.values()
        )
        chosen = record["methods"][method]["at_service_threshold"]
        right = chosen["right_among_suggested"]
        print(
            f"| {method} | {o['p@1']:.3f} | {o['p@4']:.3f} | {o['map']:.3f} "
            f"| {record['methods'][method]['enrichment']:.3f} | {table['ece']:.3f} "
            f"| {chosen['suggested']:.3f} | {'-' if right is None else f'{right:.3f}'} "
            f"| {shown} | {seconds:.1f} |",
            flush=True,
        )
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
