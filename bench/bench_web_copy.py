"""What the web copy (``web.glb``) adds to the analysis of a 1.1 M-vertex scan, in one run.

The scan is a generator moulding (egg-and-dart, painted so it has vertex colours, 1.1 M
vertices, millimetres), analysed as the analysis job does (``analyse_mesh`` at the service's
defaults: 100 k-face simplification, 300 viewpoints). Side by side, in the same process:

* ``analyse_mesh`` wall time (it includes the web copy) and its own ``web_copy_s`` timing;
* the web copy step alone, repeated on the same simplification: the nearest-vertex colour
  lookup (the analysis's own ``_nearest``, a k-d tree over the working mesh) and
  :func:`web_copy_glb`, with and without normals;
* the GLB's size, with and without normals, and a read-back check (trimesh, ``_SALIENCY``).

Targets: at most 3 s extra per 1.1 M-vertex scan, at most 5 MB.

    python bench/bench_web_copy.py [--vertices 1100000] [--runs 2] [--repeats 5]
        [--json docs/bench/web_copy.json]

The first analysis includes the first-call costs (numba kernels load from their cache, the
EGL context starts); the figures of the last run are the steady state.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from workers.geometry.analysis import _nearest, analyse_mesh  # noqa: E402
from workers.geometry.decimate import working_mesh  # noqa: E402
from workers.geometry.saliency import DEFAULT_READING, mesh_saliency  # noqa: E402
from workers.geometry.simplify import simplify  # noqa: E402
from workers.geometry.up_axis import estimate_up_axis  # noqa: E402
from workers.geometry.web_copy import SALIENCY_ATTRIBUTE, glb_json, web_copy_glb  # noqa: E402

TARGET_EXTRA_S = 3.0
TARGET_BYTES = 5_000_000


def _timed(call: Any, repeats: int) -> tuple[list[float], Any]:
    runs, result = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        result = call()
        runs.append(round(time.perf_counter() - started, 4))
    return runs, result


def _step_alone(
    vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray, repeats: int
) -> dict[str, Any]:
    """The web copy step on the same working mesh and simplification as the analysis."""
    working = working_mesh(vertices, faces, max_faces=2_000_000)  # the analysis default
    work_v = working.vertices
    count = np.maximum(np.bincount(working.inverse, minlength=len(work_v)), 1)
    work_colours = (
        np.stack(
            [
                np.bincount(working.inverse, colours[:, c].astype(np.float64), len(work_v)) / count
                for c in range(3)
            ],
            axis=1,
        )
        .round()
        .astype(np.uint8)
    )
    small_v, small_f = simplify(work_v, working.faces, target_faces=100_000)
    saliency = mesh_saliency(small_v, small_f, reading=DEFAULT_READING)
    up = estimate_up_axis(small_v, small_f).vector

    lookup_runs, nearest = _timed(lambda: _nearest(work_v, small_v), repeats)
    small_colours = work_colours[nearest]
    glb_runs, glb = _timed(
        lambda: web_copy_glb(small_v, small_f, saliency, small_colours, up=up, units="mm"),
        repeats,
    )
    flat_runs, flat = _timed(
        lambda: web_copy_glb(
            small_v, small_f, saliency, small_colours, up=up, units="mm", include_normals=False
        ),
        repeats,
    )
    whole_runs, _ = _timed(
        lambda: web_copy_glb(
            small_v,
            small_f,
            saliency,
            work_colours[_nearest(work_v, small_v)],
            up=up,
            units="mm",
        ),
        repeats,
    )
    return {
        "working_vertices": len(work_v),
        "simplified": {"vertices": len(small_v), "faces": len(small_f)},
        "colour_lookup_s": {"runs": lookup_runs, "median": statistics.median(lookup_runs)},
        "glb_with_normals_s": {"runs": glb_runs, "median": statistics.median(glb_runs)},
        "glb_without_normals_s": {"runs": flat_runs, "median": statistics.median(flat_runs)},
        "step_s": {"runs": whole_runs, "median": statistics.median(whole_runs)},
        "bytes_with_normals": len(glb),
        "bytes_without_normals": len(flat),
        "normals_bytes": len(glb) - len(flat),
        "glb": glb,
    }


def _read_back(glb: bytes, vertices: int, faces: int) -> dict[str, Any]:
    import trimesh

    started = time.perf_counter()
    mesh = trimesh.load(io.BytesIO(glb), file_type="glb", force="mesh", process=False)
    saliency = np.asarray(mesh.vertex_attributes[SALIENCY_ATTRIBUTE]).reshape(-1)
    attributes = glb_json(glb)["meshes"][0]["primitives"][0]["attributes"]
    return {
        "load_s": round(time.perf_counter() - started, 4),
        "vertices_equal": len(mesh.vertices) == vertices,
        "faces_equal": len(mesh.faces) == faces,
        "attributes": sorted(attributes),
        "saliency_range": [float(saliency.min()), float(saliency.max())],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=1_100_000)
    parser.add_argument("--runs", type=int, default=2, help="analyse_mesh runs")
    parser.add_argument("--repeats", type=int, default=5, help="runs of the step alone")
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    started = time.perf_counter()
    scan = generate_moulding(
        MouldingSpec(
            pattern="egg-and-dart", target_vertices=args.vertices, seed=args.seed, colour=True
        )
    )
    assert scan.vertex_colors is not None
    generate_s = time.perf_counter() - started
    print(f"generated {len(scan.vertices):,} vertices / {len(scan.faces):,} faces", flush=True)

    analyses = []
    for run in range(args.runs):
        started = time.perf_counter()
        analysis = analyse_mesh(
            scan.vertices, scan.faces, vertex_colors=scan.vertex_colors, units="mm"
        )
        wall = time.perf_counter() - started
        timings = analysis.summary["timings"]
        row = {
            "run": run,
            "analyse_mesh_s": round(wall, 3),
            "web_copy_s": timings["web_copy_s"],
            "web_copy_share": round(timings["web_copy_s"] / wall, 4),
            "web_glb_bytes": len(analysis.files["web.glb"][0]),
            "timings": timings,
        }
        analyses.append(row)
        print(json.dumps(row), flush=True)
    last = analysis

    alone = _step_alone(scan.vertices, scan.faces, scan.vertex_colors, args.repeats)
    glb = alone.pop("glb")
    same_bytes = glb == last.files["web.glb"][0]
    read_back = _read_back(glb, alone["simplified"]["vertices"], alone["simplified"]["faces"])
    print(json.dumps(alone), flush=True)

    steady = analyses[-1]
    record = {
        "benchmark": "web copy (web.glb) of the analysis, 1.1 M-vertex scan",
        "scan": {
            "source": "synthetic generator moulding",
            "spec": {
                "pattern": "egg-and-dart",
                "target_vertices": args.vertices,
                "seed": args.seed,
                "colour": True,
            },
            "vertices": len(scan.vertices),
            "faces": len(scan.faces),
            "units": "mm",
            "generate_s": round(generate_s, 2),
        },
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "load_average": [round(x, 2) for x in os.getloadavg()],
        },
        "analyse_mesh_runs": analyses,
        "step_alone": alone,
        "step_alone_bytes_equal_analysis": same_bytes,
        "read_back": read_back,
        "normals": {
            "included": True,
            "bytes_with": alone["bytes_with_normals"],
            "bytes_without": alone["bytes_without_normals"],
            "extra_bytes": alone["normals_bytes"],
        },
        "targets": {"extra_s": TARGET_EXTRA_S, "bytes": TARGET_BYTES},
        "met": {
            "extra_s": steady["web_copy_s"] <= TARGET_EXTRA_S
            and alone["step_s"]["median"] <= TARGET_EXTRA_S,
            "bytes": steady["web_glb_bytes"] <= TARGET_BYTES,
        },
    }
    print(json.dumps(record["met"]))
    if args.json:
        args.json.write_text(json.dumps(record, indent=2) + "\n")


if __name__ == "__main__":
    main()
