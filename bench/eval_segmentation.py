"""Motif segmentation (``workers.geometry.segmentation``) on the labelled set of ``bench/eval``.

Runs :func:`~workers.geometry.segmentation.segment_motif` on every scan of the set (108
generator scans, 9 patterns x 12, moulds and bucks included: a mould's repeat is the same
period) and reports, per class, per kind and overall:

* ``within_2pct``: the share of scans whose period is within 2 % of the truth (a scan with
  no answer is a miss), the median relative error over the answered ones, found / not found
  counts and the mean confidence;
* for ``plain`` scans (no ornament, no period): the share of *confident cuts*, i.e. results
  with ``found=True``, which must be about 0;
* the same period score for the paper's steps alone (Eq. 1's anchor and its best match,
  their distance as the period, without the refinement and verification this module adds).

Prints the tables and writes ``docs/bench/segmentation.json``. The module also provides
:func:`motif_period`, a period method for the harness::

    python -m bench.eval_segmentation                          # the full table
    python -m bench.eval_segmentation --params '{"saliency_weight": 0}' --out /tmp/x.json
    python -m bench.eval_segmentation --previews egg-and-dart-00,plain-03   # docs/images/
    python -m bench.eval period --method bench.eval_segmentation:motif_period
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from bench.eval.__main__ import _json_ready, _table
from bench.eval.dataset import DEFAULT_DATA_DIR, Item, build_dataset, load_dataset
from bench.eval.metrics import period_errors
from workers.geometry.segmentation import SegmentationParams, segment_motif

REPO = Path(__file__).resolve().parents[1]
DEFAULT_OUT = REPO / "docs" / "bench" / "segmentation.json"
#: The classes the issue sets the 95 % target for.
TARGET_CLASSES = ("egg-and-dart", "bead-and-reel", "dentil", "fret")


def motif_period(item: Item) -> float:
    """segment_motif's period (mesh units = mm here); NaN when no motif is found."""
    result = segment_motif(item.vertices, item.faces)
    return result.period if result.found else float("nan")


def _run(item: Item, params: SegmentationParams) -> dict[str, Any]:
    tick = time.perf_counter()
    result = segment_motif(item.vertices, item.faces, params=params)
    seconds = time.perf_counter() - tick
    truth = item.truth.get("period_mm")
    axis = np.asarray(item.truth["axis"]["direction"], dtype=np.float64)
    chosen = result.diagnostics.get("chosen") or {}
    paper = result.diagnostics.get("paper_match") or {}
    return {
        "name": item.name,
        "pattern": item.pattern,
        "kind": item.kind,
        "repeats": item.spec["repeats"],
        "truth_mm": truth,
        "found": result.found,
        "confidence": result.confidence,
        "period_mm": result.period if result.found else None,
        "rel_error": abs(result.period - truth) / truth if (result.found and truth) else None,
        "axis_error_deg": (
            float(np.degrees(np.arccos(min(1.0, abs(float(result.axis @ axis))))))
            if result.found
            else None
        ),
        "paper_period_mm": paper.get("period"),
        "descriptor_agreement": chosen.get("descriptor_agreement"),
        "inlier_share": chosen.get("inlier_share"),
        "window": chosen.get("window"),
        "harmonic": chosen.get("harmonic"),
        "message": result.message,
        "seconds": seconds,
    }


def _period_row(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Scores of a group of patterned scans."""
    truth = np.array([r["truth_mm"] for r in rows], dtype=np.float64)
    predicted = np.array(
        [np.nan if r["period_mm"] is None else r["period_mm"] for r in rows], dtype=np.float64
    )
    paper = np.array(
        [np.nan if r["paper_period_mm"] is None else r["paper_period_mm"] for r in rows]
    )
    errors = period_errors(predicted, truth)
    return {
        "items": len(rows),
        "within_2pct": errors["within_2pct"],
        "within_5pct": errors["within_5pct"],
        "median_rel_error": errors["rel_error"]["median"],
        "harmonic": errors["harmonic"],
        "found": sum(r["found"] for r in rows),
        "not_found": sum(not r["found"] for r in rows),
        "mean_confidence": float(np.mean([r["confidence"] for r in rows])),
        "paper_within_2pct": period_errors(paper, truth)["within_2pct"],
        "mean_seconds": float(np.mean([r["seconds"] for r in rows])),
    }


def _plain_row(rows: list[dict[str, Any]]) -> dict[str, Any]:
    return {
        "items": len(rows),
        "confident_cuts": sum(r["found"] for r in rows),
        "confident_cut_share": float(np.mean([r["found"] for r in rows])),
        "mean_confidence": float(np.mean([r["confidence"] for r in rows])),
        "max_confidence": float(np.max([r["confidence"] for r in rows])),
        "mean_seconds": float(np.mean([r["seconds"] for r in rows])),
    }


def evaluate_segmentation(
    items: list[Item], params: SegmentationParams, *, progress: bool = True
) -> dict[str, Any]:
    """Run and score segment_motif on ``items``; the dict that is written as JSON."""
    runs = []
    for number, item in enumerate(items, start=1):
        runs.append(_run(item, params))
        if progress:
            r = runs[-1]
            error = "-" if r["rel_error"] is None else f"{100 * r['rel_error']:.2f} %"
            print(
                f"[{number}/{len(items)}] {item.name:22s} {item.kind:8s} found={r['found']!s:5s}"
                f" conf={r['confidence']:.2f} error={error} ({r['seconds']:.2f} s)",
                file=sys.stderr,
            )
    patterned = [r for r in runs if r["truth_mm"] is not None]
    plain = [r for r in runs if r["truth_mm"] is None]
    target = [r for r in patterned if r["pattern"] in TARGET_CLASSES]
    per_class = {
        name: _period_row([r for r in patterned if r["pattern"] == name])
        for name in sorted({r["pattern"] for r in patterned})
    }
    per_kind = {
        name: _period_row([r for r in patterned if r["kind"] == name])
        for name in sorted({r["kind"] for r in patterned})
    }
    return {
        "task": "motif segmentation",
        "method": "workers.geometry.segmentation.segment_motif",
        "params": {k: getattr(params, k) for k in params.__dataclass_fields__},
        "per_class": per_class,
        "per_kind": per_kind,
        "target_classes": {"classes": list(TARGET_CLASSES), **_period_row(target)},
        "patterned": _period_row(patterned),
        "plain": _plain_row(plain) if plain else None,
        "per_item": runs,
    }


def _report(result: dict[str, Any]) -> str:
    headers = ["class", "scans", "<=2 %", "median err", "found", "not found", "conf", "paper <=2 %"]

    def row(name: str, s: dict[str, Any]) -> list[Any]:
        return [
            name, s["items"], s["within_2pct"], s["median_rel_error"], s["found"],
            s["not_found"], s["mean_confidence"], s["paper_within_2pct"],
        ]  # fmt: skip

    rows = [row(name, s) for name, s in result["per_class"].items()]
    rows += [row(name, s) for name, s in result["per_kind"].items()]
    rows += [
        row("target classes", result["target_classes"]),
        row("all patterned", result["patterned"]),
    ]
    text = _table(headers, rows, summaries=2 + len(result["per_kind"]))
    plain = result["plain"]
    if plain:
        text += (
            f"\nplain: {plain['confident_cuts']} confident cuts of {plain['items']}"
            f" (mean confidence {plain['mean_confidence']:.2f}, max {plain['max_confidence']:.2f})"
        )
    return text


def _render_previews(items: list[Item], names: list[str], params: SegmentationParams) -> int:
    """Write ``docs/images/segmentation-<name>.png`` for the named scans."""
    from workers.geometry.segmentation import motif_preview

    chosen = [item for item in items if item.name in names]
    for item in chosen:
        result = segment_motif(item.vertices, item.faces, params=params)
        path = REPO / "docs" / "images" / f"segmentation-{item.name}.png"
        path.write_bytes(motif_preview(result, item.vertices, item.faces))
        print(f"{path}: {result.message}")
    return 0 if len(chosen) == len(names) else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA_DIR)
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--params", default="{}", help="SegmentationParams fields as JSON")
    parser.add_argument("--only", default="", help="comma-separated classes to run")
    parser.add_argument(
        "--previews", default="", help="comma-separated scans to render to docs/images/ only"
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    fields = json.loads(args.params)
    for key, value in fields.items():  # JSON has no tuples
        if isinstance(value, list):
            fields[key] = tuple(value)
    params = SegmentationParams(**fields)
    started = time.perf_counter()
    if not (args.data / "manifest.json").is_file():
        build_dataset(args.data, progress=not args.quiet)
    dataset = load_dataset(args.data)
    if args.previews:
        return _render_previews(dataset.items, args.previews.split(","), params)
    items = dataset.items
    if args.only:
        items = [item for item in items if item.pattern in args.only.split(",")]
    result = evaluate_segmentation(items, params, progress=not args.quiet)
    result["dataset"] = dataset.summary()
    result["machine"] = {
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
    }
    result["total_s"] = time.perf_counter() - started
    print(_report(result))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(_json_ready(result), indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
