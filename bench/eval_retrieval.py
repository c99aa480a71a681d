"""Retrieval on the labelled set: saliency best view + SIFT flow vs saliency histogram vs D2.

One run over the full labelled set of ``bench/eval`` (108 generator scans, 9 patterns x 12):

* retrieval scores (precision@1, precision@4, mAP; per class and overall) of ``siftflow``
  (energy score), ``siftflow-displacement`` (the paper's score, read off the same flows),
  ``saliency-histogram`` and ``d2``, with ``best-view-l2`` (the SIFT flow prefilter),
  ``extent`` and ``random`` as references, all through the harness's ``evaluate``;
* enrichment: leave-one-out, each scan is treated as unlabelled and its k = 5 nearest
  labelled neighbours vote (``workers.geometry.retrieval.vote_labels``); the fraction whose
  top pattern vote is right, per method;
* mould vs moulding: ``flat_boundary_fraction`` + ``mould_probability`` (>= 0.5 is a mould)
  against the generator's kind.

Prints the tables and writes ``docs/bench/retrieval.json``. See ``docs/retrieval.md``.

Usage::

    python -m bench.eval_retrieval                     # full SIFT flow matrix (cached)
    python -m bench.eval_retrieval --mode rerank       # SIFT flow re-ranks the top 16 only
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.eval.__main__ import _json_ready, _table
from bench.eval.dataset import DEFAULT_DATA_DIR, build_dataset, load_dataset
from bench.eval.methods import (
    SIFTFLOW_RERANK,
    SIFTFLOW_SIZE,
    Method,
    descriptor_distances,
    evaluate,
    get_method,
    item_analysis,
    prefilter_distances,
    service_siftflow_matrix,
    siftflow_matrices,
)
from workers.geometry.retrieval import (
    FLAT_BOUNDARY_MOULD_THRESHOLD,
    flat_boundary_fraction,
    mould_probability,
    view_vector,
    vote_labels,
)

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "docs" / "bench" / "retrieval.json"
#: The three methods the issue compares, in its order; the rest are references.
COMPARED = ("siftflow", "saliency-histogram", "d2")
K_VOTE = 5


def enrichment(distances: np.ndarray, labels: Sequence[str], k: int = K_VOTE) -> dict[str, Any]:
    """Leave-one-out pattern suggestion: each item's k nearest others vote its pattern."""
    n = len(labels)
    correct = np.zeros(n, dtype=bool)
    confidence = np.zeros(n)
    for i in range(n):
        others = [j for j in range(n) if j != i]
        votes = vote_labels([[labels[j]] for j in others], distances[i, others], k=k)
        correct[i] = bool(votes) and votes[0].term == labels[i]
        confidence[i] = votes[0].confidence if votes else 0.0
    per_class = {
        name: float(correct[[label == name for label in labels]].mean())
        for name in sorted(set(labels))
    }
    return {
        "k": k,
        "accuracy": float(correct.mean()),
        "correct": int(correct.sum()),
        "items": n,
        "per_class": per_class,
        "mean_top_confidence": float(confidence.mean()),
    }


def mould_detection(items: Sequence[Any]) -> dict[str, Any]:
    """flat_boundary_fraction -> mould_probability >= 0.5 against the generator's kind."""
    rows = []
    tick = time.perf_counter()
    for item in items:
        fraction = flat_boundary_fraction(item.vertices, item.faces)
        probability = mould_probability(fraction)
        rows.append(
            {
                "name": item.name,
                "kind": item.kind,
                "fraction": fraction,
                "probability": probability,
                "predicted_mould": probability >= 0.5,
            }
        )
    seconds = time.perf_counter() - tick
    truth = np.array([row["kind"] == "mould" for row in rows])
    predicted = np.array([row["predicted_mould"] for row in rows])
    per_kind = {}
    for kind in sorted({row["kind"] for row in rows}):
        mask = np.array([row["kind"] == kind for row in rows])
        fractions = np.array([row["fraction"] for row in rows])[mask]
        per_kind[kind] = {
            "items": int(mask.sum()),
            "correct": int((predicted[mask] == truth[mask]).sum()),
            "accuracy": float((predicted[mask] == truth[mask]).mean()),
            "fraction_min": float(fractions.min()),
            "fraction_max": float(fractions.max()),
        }
    errors = [
        {k: row[k] for k in ("name", "kind", "fraction", "probability")}
        for row in rows
        if row["predicted_mould"] != (row["kind"] == "mould")
    ]
    return {
        "threshold_fraction": FLAT_BOUNDARY_MOULD_THRESHOLD,
        "items": len(rows),
        "accuracy": float((predicted == truth).mean()),
        "true_moulds": int(truth.sum()),
        "predicted_moulds": int(predicted.sum()),
        "false_positives": int((predicted & ~truth).sum()),
        "false_negatives": int((~predicted & truth).sum()),
        "per_kind": per_kind,
        "errors": errors,
        "ms_a_scan": 1000 * seconds / len(rows),
    }


#: Prefilter sizes the sweep tries (the collection minus the query is the exhaustive end).
PREFILTER_SWEEP = (1, 2, 4, 8, 12, 16, 24, 32, 48, 64)


def reranked(energy: np.ndarray, coarse: np.ndarray, m: int) -> np.ndarray:
    """Each query's ``m`` nearest by the prefilter, ranked by SIFT flow, ahead of the rest
    in prefilter order: what the service returns with ``similarity_prefilter = m``."""
    n = len(energy)
    masked = np.where(np.eye(n, dtype=bool), np.inf, coarse)
    top = np.argsort(masked, axis=1, kind="stable")[:, :m]
    out = coarse + (np.nanmax(energy) + 1.0)  # behind every SIFT-flow distance
    rows = np.arange(n)[:, None]
    out[rows, top] = energy[rows, top]
    np.fill_diagonal(out, 0.0)
    return out


def prefilter_sweep(items: Sequence[Any], energy: np.ndarray, dataset: Any) -> dict[str, Any]:
    """p@1, p@4 and mAP when SIFT flow re-ranks only the prefilter's top M, for each M, with
    the product's prefilter (``view_vector``: the best view at 16 x 16, mean removed, unit
    length; L2), against the exhaustive ranking; and the smallest M within 0.02 of it."""
    vectors = np.stack([view_vector(item_analysis(item).best_view) for item in items])
    coarse = np.linalg.norm(vectors[:, None, :] - vectors[None, :, :], axis=2)
    exhaustive = evaluate("retrieval", _fixed("siftflow", "", energy), dataset)["overall"]
    rows = []
    for m in [m for m in PREFILTER_SWEEP if m < len(items) - 1]:
        scores = evaluate("retrieval", _fixed(f"m{m}", "", reranked(energy, coarse, m)), dataset)
        rows.append({"m": m, **{f: scores["overall"][f] for f in ("p@1", "p@4", "map")}})
    prefilter_only = evaluate("retrieval", _fixed("view-vector", "", coarse), dataset)["overall"]
    enough = [r["m"] for r in rows if exhaustive["p@4"] - r["p@4"] <= 0.02]
    return {
        "exhaustive": {f: exhaustive[f] for f in ("p@1", "p@4", "map")},
        "prefilter_only": {f: prefilter_only[f] for f in ("p@1", "p@4", "map")},
        "by_m": rows,
        "smallest_m_within_0.02_p@4": min(enough) if enough else None,
    }


def _fixed(name: str, description: str, distances: np.ndarray) -> Method:
    """A matrix method returning already computed distances (so evaluate scores them)."""
    return Method("retrieval", name, lambda items: distances, matrix=True, description=description)


def _descriptor_matrix(method: Method, items: Sequence[Any]) -> np.ndarray:
    return descriptor_distances([method.function(item) for item in items], method.metric)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m bench.eval_retrieval", description=__doc__)
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument(
        "--mode",
        choices=("full", "rerank"),
        default="full",
        help="SIFT flow over all pairs, or re-ranking the prefilter's top M (%(default)s)",
    )
    parser.add_argument("--rerank", type=int, default=SIFTFLOW_RERANK, help="M for --mode rerank")
    parser.add_argument("--quiet", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    started = time.perf_counter()
    build_dataset(args.data, progress=not args.quiet)
    dataset = load_dataset(args.data)
    items = dataset.items
    labels = [item.pattern for item in items]

    # 1. the analysis of every scan (cached under <data>/analysis/)
    tick = time.perf_counter()
    analyses = [item_analysis(item) for item in items]
    analysis_s = time.perf_counter() - tick
    analysis = {
        "items": len(items),
        "from_cache": sum(a.cached for a in analyses),
        "wall_s": analysis_s,
        "analyse_mesh_s_mean": float(np.mean([a.seconds for a in analyses])),
    }
    if not args.quiet:
        print(
            f"analysis: {len(items)} scans ({analysis['from_cache']} cached) in "
            f"{analysis_s:.1f} s, analyse_mesh {analysis['analyse_mesh_s_mean']:.2f} s a scan",
            file=sys.stderr,
        )

    # 2. distance matrices
    matrices: dict[str, tuple[str, np.ndarray, float]] = {}
    tick = time.perf_counter()
    flows = siftflow_matrices(items, mode=args.mode, rerank=args.rerank, progress=not args.quiet)
    flow_s = time.perf_counter() - tick
    how = (
        "all pairs" if args.mode == "full" else f"re-ranking the top {args.rerank} of best-view-l2"
    )
    matrices["siftflow"] = (
        f"SIFT flow energy per pixel, {SIFTFLOW_SIZE}^2 best views, {how}, symmetrised",
        flows["energy"],
        flow_s,
    )
    matrices["siftflow-displacement"] = (
        f"SIFT flow mean displacement (the paper's score), same flows, {how}, symmetrised",
        flows["displacement"],
        flow_s,
    )
    tick = time.perf_counter()
    matrices["siftflow-service"] = (
        "SIFT flow as the service ranks (siftflow_rerank): normalised strips, one alignment "
        "query to candidate, the candidate turned when its profile reads upside down",
        service_siftflow_matrix(items, progress=not args.quiet),
        time.perf_counter() - tick,
    )
    for name in ("saliency-histogram", "d2", "extent", "random"):
        method = get_method("retrieval", name)
        tick = time.perf_counter()
        if method.matrix:
            d = np.asarray(method.function(items), dtype=np.float64)
        else:
            d = _descriptor_matrix(method, items)
        matrices[name] = (method.description, d, time.perf_counter() - tick)
    tick = time.perf_counter()
    matrices["best-view-l2"] = (
        get_method("retrieval", "best-view-l2").description,
        prefilter_distances(items),
        time.perf_counter() - tick,
    )

    # 3. scores
    results: dict[str, Any] = {}
    for name, (description, d, seconds) in matrices.items():
        scored = evaluate("retrieval", _fixed(name, description, d), dataset)
        scored["timing"] = {"distances_s": seconds}
        scored["enrichment"] = enrichment(d, labels)
        results[name] = scored
    moulds = mould_detection(items)
    sweep = prefilter_sweep(items, flows["energy"], dataset) if args.mode == "full" else None

    # 4. report
    names = list(matrices)
    print(
        f"retrieval on {len(items)} scans ({dataset.summary()['classes']} classes), "
        f"SIFT flow mode {args.mode}"
    )
    rows = [
        [
            name,
            results[name]["overall"]["p@1"],
            results[name]["overall"]["p@4"],
            results[name]["overall"]["map"],
            results[name]["enrichment"]["accuracy"],
            matrices[name][2],
        ]
        for name in names
    ]
    print(_table(["method", "p@1", "p@4", "mAP", f"vote@{K_VOTE}", "seconds"], rows, 0))
    for figure, label in (("map", "mAP"), ("p@4", "p@4")):
        print(f"\nper class {label}")
        classes = list(results["siftflow"]["per_class"])
        rows = [[c, *[results[n]["per_class"][c][figure] for n in names]] for c in classes]
        rows.append(["overall", *[results[n]["overall"][figure] for n in names]])
        print(_table(["class", *names], rows, 1))
    print(f"\nenrichment: top pattern vote of the {K_VOTE} nearest correct, per class")
    classes = list(results["siftflow"]["enrichment"]["per_class"])
    rows = [[c, *[results[n]["enrichment"]["per_class"][c] for n in names]] for c in classes]
    rows.append(["overall", *[results[n]["enrichment"]["accuracy"] for n in names]])
    print(_table(["class", *names], rows, 1))
    print(
        f"\nmould vs moulding (flat boundary >= threshold {FLAT_BOUNDARY_MOULD_THRESHOLD}): "
        f"accuracy {moulds['accuracy']:.3f}, {moulds['false_positives']} false positives, "
        f"{moulds['false_negatives']} false negatives"
    )
    rows = [
        [k, v["items"], v["accuracy"], v["fraction_min"], v["fraction_max"]]
        for k, v in moulds["per_kind"].items()
    ]
    print(_table(["kind", "items", "accuracy", "fraction min", "fraction max"], rows, 0))

    if sweep is not None:
        print("\nSIFT flow re-ranking the prefilter's top M (the service's similarity_prefilter)")
        rows = [[r["m"], r["p@1"], r["p@4"], r["map"]] for r in sweep["by_m"]]
        rows.append(["all", *sweep["exhaustive"].values()])
        rows.append(["0 (prefilter)", *sweep["prefilter_only"].values()])
        print(_table(["M", "p@1", "p@4", "mAP"], rows, 0))
        print(
            f"smallest M with p@4 within 0.02 of exhaustive: {sweep['smallest_m_within_0.02_p@4']}"
        )

    figures = {
        "p@1": lambda n: results[n]["overall"]["p@1"],
        "p@4": lambda n: results[n]["overall"]["p@4"],
        "map": lambda n: results[n]["overall"]["map"],
        "enrichment": lambda n: results[n]["enrichment"]["accuracy"],
    }
    best = {f: max(COMPARED, key=get) for f, get in figures.items()}
    targets = {
        "siftflow_first_on_every_overall_figure": all(b == "siftflow" for b in best.values()),
        "best_by_figure": best,
        "siftflow_p@4_at_least_0.9": results["siftflow"]["overall"]["p@4"] >= 0.9,
        "siftflow_enrichment_at_least_0.9": results["siftflow"]["enrichment"]["accuracy"] >= 0.9,
    }
    print("\ntargets:", json.dumps(targets))
    out = {
        "dataset": dataset.summary(),
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
        "siftflow": {
            "mode": args.mode,
            "rerank": args.rerank if args.mode == "rerank" else None,
            "image_size": SIFTFLOW_SIZE,
            "seconds": flow_s,
        },
        "analysis": analysis,
        "methods": results,
        "mould_detection": moulds,
        "prefilter_sweep": sweep,
        "targets": targets,
        "total_s": time.perf_counter() - started,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_json_ready(out), indent=1, allow_nan=False) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
