"""Speed of the self-intersection check (``workers.geometry.fabrication.intersections``).

Target: under 0.3 s for a closed mesh of 200,000 faces, after numba's kernels are compiled
(or loaded from their cache). Cases: manifold3d spheres of about 50k, 200k and 330k faces
(subdivided octahedra: evenly sized faces), trimesh's icosphere of 327,680 faces, and two
harder ones: a sphere fused with a box (a few long, large faces beside fine ones: the grid
and the tree both work) and two overlapping spheres in one mesh (thousands of crossing
pairs; the search stops at the limit of 100). One warm-up call per case is not timed; the
median of ``--runs`` calls is reported with the fastest.

    python -m bench.bench_self_intersections              # every case, 5 runs each
    python -m bench.bench_self_intersections --runs 9 --json out.json

The machine may be shared: the load average before and after is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from workers.geometry.fabrication.intersections import self_intersecting_pairs  # noqa: E402

TARGET_S = 0.3  # for 200,000 faces
Mesh = tuple[np.ndarray, np.ndarray]


def manifold_sphere(faces: int, radius: float = 50.0) -> Mesh:
    """A manifold3d sphere of about ``faces`` faces (it has ~segments² / 2)."""
    import manifold3d

    segments = 4 * round(np.sqrt(2 * faces) / 4)
    mesh = manifold3d.Manifold.sphere(radius, segments).to_mesh64()
    return np.asarray(mesh.vert_properties)[:, :3].copy(), np.asarray(mesh.tri_verts, np.int64)


def icosphere(subdivisions: int = 7, radius: float = 50.0) -> Mesh:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(sphere.vertices), np.asarray(sphere.faces, dtype=np.int64)


def sphere_and_box(faces: int) -> Mesh:
    """A sphere fused with a long box and cut by a cylinder: the kernel's long slivers."""
    import manifold3d

    segments = 4 * round(np.sqrt(2 * faces) / 4)
    solid = manifold3d.Manifold.sphere(50.0, segments) + manifold3d.Manifold.cube(
        (120.0, 40.0, 40.0)
    ).translate((-10.0, -20.0, -20.0))
    solid -= manifold3d.Manifold.cylinder(200.0, 10.0, 10.0, 64).translate((0.0, 0.0, -100.0))
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties)[:, :3].copy(), np.asarray(mesh.tri_verts, np.int64)


def overlapping_spheres(faces: int) -> Mesh:
    """Two spheres concatenated, not unioned: their faces cross along a circle."""
    vertices, triangles = manifold_sphere(faces // 2)
    return (
        np.vstack([vertices, vertices + [30.0, 10.0, 0.0]]),
        np.vstack([triangles, triangles + len(vertices)]),
    )


CASES: dict[str, Callable[[], Mesh]] = {
    "sphere 50k": lambda: manifold_sphere(50_000),
    "sphere 200k": lambda: manifold_sphere(200_000),
    "sphere 330k": lambda: manifold_sphere(330_000),
    "icosphere(7)": icosphere,
    "sphere + box 300k": lambda: sphere_and_box(300_000),
    "two spheres 200k": lambda: overlapping_spheres(200_000),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--cases", nargs="*", choices=sorted(CASES), default=list(CASES))
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    result: dict = {"load_before": os.getloadavg(), "cpus": os.cpu_count(), "cases": {}}
    print(f"load average {result['load_before'][0]:.2f} on {result['cpus']} cpus")
    print(f"{'case':20s} {'faces':>8s} {'pairs':>6s} {'median s':>9s} {'min s':>7s}")
    for name in args.cases:
        vertices, faces = CASES[name]()
        pairs = self_intersecting_pairs(vertices, faces)  # warm-up: compiles or loads
        times = []
        for _ in range(args.runs):
            start = time.perf_counter()
            self_intersecting_pairs(vertices, faces)
            times.append(time.perf_counter() - start)
        median = statistics.median(times)
        result["cases"][name] = {
            "faces": len(faces),
            "pairs": len(pairs),
            "median_s": median,
            "min_s": min(times),
            "runs_s": times,
        }
        print(f"{name:20s} {len(faces):8d} {len(pairs):6d} {median:9.3f} {min(times):7.3f}")
    result["load_after"] = os.getloadavg()
    print(f"load average {result['load_after'][0]:.2f}; target {TARGET_S} s at 200k faces")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
