"""Motif segmentation on meshes made the way other tools make them (issue 18), the settings
before issue 18 and the current ones side by side, in one run.

Sets (each item's period is known, except the negatives):

* ``cad``: CAD-style ornament built by ``synthetic/cad_ornament.py`` with manifold3d booleans
  and extrusions (Gothic arcade, dentil course, Greek key, rosettes in panels; three sizes
  each, straight and in a random pose): long thin triangles, large flat faces, no noise;
* ``decimated``: the labelled set's patterned scans QSlim-simplified to 10 % of their faces;
* ``remeshed``: the same scans re-triangulated by vertex clustering at their own density
  (every triangle replaced; ``bench/bench_retrieval_splits.py``'s variants);
* ``negatives``: where no motif may be cut: the CAD plain moulding, single rosette and run of
  differing rosettes, the labelled set's plain mouldings, and the three real scans of
  ``tests/data/real`` (a bust, a head, a lion).

Reported per set and settings: the share within 2 % of the true period (a miss counts as
wrong), confident cuts on the negatives, the paths that found the motifs, and seconds per
item. The generator's own families are scored by ``python -m bench.eval_segmentation``.

    python bench/bench_segmentation_robustness.py --json docs/bench/segmentation_robustness.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.bench_retrieval_splits import variant_mesh  # noqa: E402
from bench.eval.dataset import load_dataset  # noqa: E402
from synthetic.cad_ornament import cad_negatives, cad_set  # noqa: E402
from tests.support.real_data import DEMOSTHENES, LAURANA, LION  # noqa: E402
from workers.geometry.mesh_io import format_from_filename, load_mesh  # noqa: E402
from workers.geometry.segmentation import SegmentationParams, segment_motif  # noqa: E402

SETTINGS = {
    "before issue 18": SegmentationParams(
        surface_registration=False, axial_candidates=False, cut_where_plain=False
    ),
    "now": SegmentationParams(),
}


def items(limit: int | None) -> dict[str, list[tuple[str, np.ndarray, np.ndarray, float]]]:
    """Per set: (name, vertices, faces, true period or NaN)."""
    sets: dict[str, list[tuple[str, np.ndarray, np.ndarray, float]]] = {
        "cad": [(p.name, p.vertices, p.faces, p.period) for p in cad_set(poses=1)],
        "decimated": [],
        "remeshed": [],
        "negatives": [(p.name, p.vertices, p.faces, p.period) for p in cad_negatives()],
    }
    labelled = list(load_dataset().items)
    patterned = [i for i in labelled if i.truth.get("period_mm")][:limit]
    for item in patterned:
        for variant in ("decimated", "remeshed"):
            v, f = variant_mesh(variant, item.vertices, item.faces)
            sets[variant].append((f"{item.name}-{variant}", v, f, float(item.truth["period_mm"])))
    for item in [i for i in labelled if not i.truth.get("period_mm")]:
        sets["negatives"].append((item.name, item.vertices, item.faces, float("nan")))
    for path in (LAURANA, LION, DEMOSTHENES):
        loaded = load_mesh(path, format_from_filename(path.name))
        sets["negatives"].append((path.stem, loaded.vertices, loaded.faces, float("nan")))
    return sets


def run(name: str, v: np.ndarray, f: np.ndarray, period: float, params: SegmentationParams):
    tick = time.perf_counter()
    result = segment_motif(v, f, params=params)
    seconds = time.perf_counter() - tick
    error = abs(result.period - period) / period if result.found and np.isfinite(period) else None
    return {
        "name": name,
        "faces": len(f),
        "truth": None if not np.isfinite(period) else period,
        "found": result.found,
        "period": result.period if result.found else None,
        "rel_error": error,
        "confidence": result.confidence,
        "path": result.path,
        "seconds": seconds,
    }


def summary(rows: list[dict], negative: bool) -> dict:
    seconds = float(np.mean([r["seconds"] for r in rows]))
    if negative:
        cuts = [r["name"] for r in rows if r["found"]]
        return {"items": len(rows), "confident_cuts": len(cuts), "cut": cuts, "mean_s": seconds}
    within = [r["rel_error"] is not None and r["rel_error"] <= 0.02 for r in rows]
    return {
        "items": len(rows),
        "within_2pct": float(np.mean(within)),
        "misses": [r["name"] for r, ok in zip(rows, within, strict=True) if not ok],
        "paths": dict(Counter(r["path"] for r in rows if r["found"])),
        "mean_s": seconds,
        "max_s": float(max(r["seconds"] for r in rows)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limit", type=int, help="patterned generator scans per variant")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    sets = items(args.limit)
    record: dict = {"sets": {}, "items": {}}
    print("| set | items | " + " | ".join(SETTINGS) + " |")
    print("|---|---|" + "---|" * len(SETTINGS))
    for set_name, members in sets.items():
        negative = set_name == "negatives"
        cells, record["sets"][set_name], record["items"][set_name] = [], {}, {}
        for label, params in SETTINGS.items():
            rows = [run(*member, params) for member in members]
            record["items"][set_name][label] = rows
            scored = summary(rows, negative)
            record["sets"][set_name][label] = scored
            cells.append(
                f"{scored['confident_cuts']} confident cuts"
                if negative
                else f"{scored['within_2pct']:.3f} within 2 % ({scored['mean_s']:.2f} s)"
            )
        print(f"| {set_name} | {len(members)} | " + " | ".join(cells) + " |", flush=True)
    for set_name, by_settings in record["sets"].items():
        now = by_settings["now"]
        print(f"{set_name}: now {json.dumps({k: v for k, v in now.items() if k != 'mean_s'})}")
    if args.json:
        args.json.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
