"""Benchmark fabrication (workers/geometry/fabrication/) on a 100,000-face motif.

    python bench/bench_fabrication.py           # docs/bench/fabrication.json
    python bench/bench_fabrication.py --quick   # a 20,000-face motif (development)

Targets (issue 8, 2 cores): the motif to a closed solid plus printer-sized pieces in at most
2 s, and a casting mould in at most 3 s. Each stage is timed separately, median of 5 runs
after one warm-up (numba's first compile is not part of a job on a warm worker):

* ``solid``: ``motif_solid`` as an order runs it (issue 18): the capped-slab test, then
  ``relief_solid`` (close the relief by walls, caps and back) + ``validate``, falling back to
  the height field only if that fails (this motif does not: the fallback is timed apart);
* ``solid_height_field``: the fallback, ``heightfield_solid`` + ``validate``, on the same motif;
* ``pieces``: ``split_to_fit`` with registration pins + ``validate`` of every piece;
* ``mould``: ``casting_mould`` + ``validate``; ``two_part_mould``: ``two_part_mould`` +
  ``validate`` of both halves.

The motif is cut at the generator's true boundaries from an egg-and-dart moulding at 5 x
scale (a 250 mm period, a cross-section larger than the printer), so the pieces really are
cut across and along. The load average is recorded: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from workers.geometry.fabrication.mould import casting_mould, two_part_mould  # noqa: E402
from workers.geometry.fabrication.order_parts import Order, SourceSurface, motif_solid  # noqa: E402
from workers.geometry.fabrication.pieces import PinSpec, split_to_fit  # noqa: E402
from workers.geometry.fabrication.rebuild import heightfield_solid  # noqa: E402
from workers.geometry.fabrication.validation import validate  # noqa: E402

REPEATS = 5


def _motif_surface(target_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:  # type: ignore[type-arg]
    repeats = 3
    spec = MouldingSpec(
        pattern="egg-and-dart",
        period_mm=50.0,
        repeats=repeats,
        scale=5.0,
        target_vertices=int(target_faces * repeats / 2 * 1.1),
        noise_mm=0.1,
        seed=8,
    )
    scan = generate_moulding(spec)
    truth = scan.truth
    axis = np.asarray(truth["axis"]["direction"])
    start = float(np.asarray(truth["axis"]["origin"]) @ axis)
    first, second = truth["motif_boundaries_mm"][1:3]
    return scan.vertices, scan.faces, axis, (start + first, start + second)


def _timed(function: Any, repeats: int) -> tuple[list[float], Any]:
    function()  # warm-up: JIT compiles, caches
    seconds, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        seconds.append(time.perf_counter() - start)
    return seconds, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs/bench/fabrication.json")
    args = parser.parse_args()
    target_faces = 20_000 if args.quick else 100_000
    vertices, faces, axis, between = _motif_surface(target_faces)
    load_before = os.getloadavg()

    big = (2000.0, 2000.0, 2000.0)
    source = SourceSurface(vertices, faces, axis=axis, between=between)

    def solid() -> Any:
        motif, _ = motif_solid(source, Order(product="motif", build_volume_mm=big))
        return motif, validate(motif, build_volume=big)  # for the record, not timed twice

    order = Order(product="motif", build_volume_mm=big)
    solid_seconds, _ = _timed(lambda: motif_solid(source, order)[0], REPEATS)
    motif, motif_check = solid()

    def field() -> Any:
        rebuilt = heightfield_solid(vertices, faces, axis=axis, between=between)
        return rebuilt, validate(rebuilt, build_volume=big)

    field_seconds, (rebuilt, rebuilt_check) = _timed(field, REPEATS)
    relief_faces = int(motif.info.get("surface_faces", 0)) or None

    def pieces() -> Any:
        split = split_to_fit(motif, period_mm=motif.info["period_mm"], pins=PinSpec())
        return split, [validate(p) for p in split.pieces]

    pieces_seconds, (split, checks) = _timed(pieces, REPEATS)

    def mould() -> Any:
        negative = casting_mould(motif, wall_mm=10.0)
        return negative, validate(negative, build_volume=(2000.0, 2000.0, 2000.0))

    mould_seconds, (negative, mould_check) = _timed(mould, REPEATS)

    def two_part() -> Any:
        halves = two_part_mould(motif, wall_mm=10.0)
        return halves, [validate(h, build_volume=big) for h in halves]

    two_part_seconds, (_, half_checks) = _timed(two_part, REPEATS)
    solid_median = statistics.median(solid_seconds)
    pieces_median = statistics.median(pieces_seconds)
    record = {
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "load_average": {"before": load_before, "after": os.getloadavg()},
        "motif": {
            "surface_faces": relief_faces,
            "solid_faces": len(motif.faces),
            "size_mm": np.round(motif.extents, 2).tolist(),
            "printable": motif_check.printable,
            "front": motif.info.get("front"),
        },
        "height_field": {
            "faces": len(rebuilt.faces),
            "printable": rebuilt_check.printable,
            "volume_vs_scans_own": rebuilt.volume / motif.volume,
            "front": rebuilt.info["front"],
        },
        "pieces": {
            "count": len(split.pieces),
            "grid": list(split.grid),
            "all_printable": all(c.printable for c in checks),
            "volume_error": abs(
                sum(p.volume for p in split.pieces) - split.pin_volume_mm3 - motif.volume
            )
            / motif.volume,
        },  # fmt: skip
        "mould": {"faces": len(negative.faces), "printable": mould_check.printable},
        "two_part_mould": {"printable": all(c.watertight for c in half_checks)},
        "seconds": {
            "solid": solid_seconds,
            "pieces": pieces_seconds,
            "mould": mould_seconds,
            "solid_height_field": field_seconds,
            "two_part_mould": two_part_seconds,
        },
        "median_seconds": {
            "solid_plus_pieces": solid_median + pieces_median,
            "solid": solid_median,
            "pieces": pieces_median,
            "mould": statistics.median(mould_seconds),
            "solid_plus_mould": solid_median + statistics.median(mould_seconds),
            "solid_height_field": statistics.median(field_seconds),
            "height_field_plus_pieces": statistics.median(field_seconds) + pieces_median,
            "solid_plus_two_part_mould": solid_median + statistics.median(two_part_seconds),
        },
        "targets": {"solid_plus_pieces": 2.0, "solid_plus_mould": 3.0},
    }
    print(json.dumps(record, indent=2))
    if not args.quick:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
