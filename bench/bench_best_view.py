"""Benchmark the best 2D view (seed 001 §5.2): 300 viewpoints on a ~100k-face moulding.

Targets: the whole best view (tight sphere, 300 cameras, depth-buffer visibility, Eq. 6-8)
within 3 s wall on 2 cores (issue 16: 1.5 s, moonshot 0.5 s), and at least 3x faster than the
baseline of one embree ray per vertex per view (trimesh's ``RayMeshIntersector`` on
embreex), run in the same process on the same cameras; the two visibility methods must
agree on most vertices.

    python bench/bench_best_view.py                     # default depth resolution, 3 runs
    python bench/bench_best_view.py --resolutions 256 384 512 --json out.json

The machine may be shared: the load average before and after and the process CPU time are
printed with the wall times (llvmpipe's threads count in the process CPU time).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from synthetic import MouldingSpec, generate_moulding  # noqa: E402
from workers.geometry import views  # noqa: E402
from workers.geometry.render import Renderer  # noqa: E402


def umbrella_saliency(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """A curvature proxy standing in for the saliency module: distance of each vertex from
    the mean of its neighbours."""
    import scipy.sparse as sp

    i = faces[:, [0, 1, 2, 1, 2, 0]].ravel()
    j = faces[:, [1, 2, 0, 0, 1, 2]].ravel()
    a = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(len(vertices),) * 2).tocsr()
    a.data[:] = 1.0
    degree = np.asarray(a.sum(axis=1)).ravel()
    return np.linalg.norm(vertices - (a @ vertices) / degree[:, None], axis=1)


def timed(fn, *args, **kwargs):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, default=50_000)
    parser.add_argument("--viewpoints", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--resolutions", type=int, nargs="*", default=[], help="also time these depth sizes"
    )
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    result: dict = {"load_before": os.getloadavg(), "cpus": os.cpu_count()}
    g = generate_moulding(MouldingSpec(pattern="egg-and-dart", target_vertices=args.vertices))
    v, f = g.vertices, g.faces
    saliency = umbrella_saliency(v, f)
    result["mesh"] = {"vertices": len(v), "faces": len(f)}
    default_resolution = views.depth_resolution(len(v))
    print(f"mesh: {len(v)} vertices, {len(f)} faces; default depth {default_resolution}^2")

    renderer, cold, _ = timed(Renderer)
    (_, cold, _) = timed(lambda: views.best_view(v, f, saliency, viewpoints=4, renderer=renderer))
    result["cold_start_s"] = cold  # context creation + shader compilation + one tiny run
    print(f"renderer: {renderer.info['GL_RENDERER']}; cold start (4 views) {cold:.3f} s")

    # The baseline first: one embree ray per vertex per view, the same cameras.
    cameras = views.viewpoint_cameras(v, views.sphere_viewpoints(args.viewpoints))
    eyes = np.array([c.eye for c in cameras])
    reference, ray_wall, ray_cpu = timed(views.visible_vertices_raycast, v, f, eyes)
    x = reference @ saliency
    y = reference.sum(axis=1).astype(float)
    ray_best = int(np.argmax((x - x.min()) / np.ptp(x) + (y - y.min()) / np.ptp(y)))
    result["baseline"] = {
        "raycast_visibility_wall_s": ray_wall,
        "raycast_cpu_s": ray_cpu,
        "rays": int(reference.size),
        "raycast_best_index": ray_best,
    }
    print(
        f"baseline embree ray cast ({reference.size / 1e6:.1f} M rays): visibility alone "
        f"{ray_wall:.2f} s wall ({ray_cpu:.2f} s cpu); its best view #{ray_best}"
    )

    runs = []
    for resolution in [None, *args.resolutions]:
        label = resolution or default_resolution
        walls, cpus, profiles = [], [], []
        for _ in range(args.repeat):
            renderer.profile = {}
            best, wall, cpu = timed(
                views.best_view,
                v,
                f,
                saliency,
                viewpoints=args.viewpoints,
                resolution=resolution,
                renderer=renderer,
            )
            profile = {k: x for k, x in renderer.profile.items() if not k.startswith("_")}
            renderer.profile = None
            walls.append(wall)
            cpus.append(cpu)
            profiles.append(profile)
        # The profiled runs wait for the GPU after every stage; time one more run without.
        _, unprofiled, _ = timed(
            views.best_view,
            v,
            f,
            saliency,
            viewpoints=args.viewpoints,
            resolution=resolution,
            renderer=renderer,
        )
        depth = views.visible_vertices(v, f, cameras, resolution=resolution, renderer=renderer)
        agreement = (depth == reference).mean(axis=1)
        angle = np.degrees(
            np.arccos(np.clip(best.direction @ cameras[ray_best].direction, -1.0, 1.0))
        )
        fastest = int(np.argmin(walls))
        all_walls = walls + [unprofiled]
        runs.append(
            {
                "resolution": label,
                "wall_s": walls,
                "cpu_s": cpus,
                "unprofiled_wall_s": unprofiled,
                "min_wall_s": min(all_walls),
                "median_wall_s": statistics.median(all_walls),
                "per_view_ms": 1e3 * min(all_walls) / args.viewpoints,
                "stages_s_fastest_profiled_run": profiles[fastest],
                "best_index": best.index,
                "best_direction": best.direction.tolist(),
                "agreement_mean": float(agreement.mean()),
                "agreement_worst_view": float(agreement.min()),
                "false_visible": float((depth & ~reference).mean()),
                "false_hidden": float((~depth & reference).mean()),
                "best_direction_vs_raycast_deg": float(angle),
                "speedup_vs_raycast_visibility": ray_wall / statistics.median(all_walls),
            }
        )
        r = runs[-1]
        stages = ", ".join(f"{k} {t:.3f}" for k, t in profiles[fastest].items())
        print(
            f"best view @ {label}^2: wall {', '.join(f'{w:.3f}' for w in walls)} "
            f"(+ unprofiled {unprofiled:.3f}) s, median {r['median_wall_s']:.3f} s; "
            f"cpu {', '.join(f'{c:.2f}' for c in cpus)} s; per view {r['per_view_ms']:.2f} ms"
            f"\n    stages [{stages}]"
            f"\n    agreement with rays {r['agreement_mean']:.4f} (worst view "
            f"{r['agreement_worst_view']:.4f}; false visible {r['false_visible']:.4f}, false "
            f"hidden {r['false_hidden']:.4f}); best #{best.index} "
            f"{np.round(best.direction, 3)}, {angle:.1f}° from the rays' best; speed-up "
            f"{r['speedup_vs_raycast_visibility']:.1f}x"
        )
    result["runs"] = runs
    result["load_after"] = os.getloadavg()
    print(f"load average before {result['load_before']}, after {result['load_after']}")
    main_run = runs[0]
    targets = {
        "best view <= 3 s wall (median)": bool(main_run["median_wall_s"] <= 3.0),
        "best view <= 1.5 s wall (median; issue 16)": bool(main_run["median_wall_s"] <= 1.5),
        "best view <= 0.5 s wall (median; issue 16's moonshot)": bool(
            main_run["median_wall_s"] <= 0.5
        ),
        ">= 3x faster than the ray-cast baseline": bool(
            main_run["speedup_vs_raycast_visibility"] >= 3.0
        ),
        "visibility agreement >= 0.95": bool(main_run["agreement_mean"] >= 0.95),
    }
    result["targets"] = targets
    for name, ok in targets.items():
        print(f"  {'PASS' if ok else 'FAIL'}  {name}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
