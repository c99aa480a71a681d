"""Benchmark the pure ingest geometry: sniff + load_mesh + describe_mesh on a large PLY.

Generates a scan-like binary little-endian PLY (a relief surface on a regular
grid, ~1.1 million vertices and ~2.2 million triangles, with float normals and
uchar RGBA colours, laid out like VCG/MeshLab output), then measures each
stage in a fresh Python process so the reported peak RSS belongs to ingest
alone.

Usage::

    python bench/bench_ingest_geometry.py                 # default size, 3 runs
    python bench/bench_ingest_geometry.py --vertices 4000000 --repeat 1
    python bench/bench_ingest_geometry.py --keep /tmp/bench   # keep the generated file

Wall times are per stage for each run; peak RSS is the child process's
high-water mark (``VmHWM``), shown next to the high-water mark after
imports so the data-dependent part is visible.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]


def write_relief_ply(path: Path, target_vertices: int) -> tuple[int, int]:
    """Write a binary PLY relief grid with about ``target_vertices`` vertices.

    Returns
    -------
    (vertex_count, face_count) : tuple of int
    """
    side = max(2, int(round(np.sqrt(target_vertices))))
    u, v = np.meshgrid(np.linspace(0.0, 400.0, side), np.linspace(0.0, 400.0, side), indexing="ij")
    height = 6.0 * np.sin(u / 17.0) * np.cos(v / 23.0) + 2.0 * np.sin((u + v) / 5.0)
    vertex = np.empty(
        side * side,
        dtype=[
            ("x", "<f4"), ("y", "<f4"), ("z", "<f4"),
            ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
            ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1"),
        ],
    )  # fmt: skip
    vertex["x"], vertex["y"], vertex["z"] = u.ravel(), v.ravel(), height.ravel()
    vertex["nx"], vertex["ny"], vertex["nz"] = 0.0, 0.0, 1.0
    shade = np.clip(128 + 10 * height.ravel(), 0, 255).astype(np.uint8)
    vertex["red"], vertex["green"], vertex["blue"], vertex["alpha"] = shade, shade, 200, 255

    rows, cols = np.meshgrid(np.arange(side - 1), np.arange(side - 1), indexing="ij")
    a = (rows * side + cols).ravel()
    b, c, d = a + 1, a + side, a + side + 1
    face = np.empty(2 * a.size, dtype=[("count", "u1"), ("indices", "<i4", (3,))])
    face["count"] = 3
    face["indices"][0::2] = np.stack([a, b, d], axis=1)
    face["indices"][1::2] = np.stack([a, d, c], axis=1)

    header = "\n".join(
        [
            "ply",
            "format binary_little_endian 1.0",
            "comment synthetic relief for bench_ingest_geometry.py",
            "comment units mm",
            f"element vertex {vertex.size}",
            *(f"property float {name}" for name in ("x", "y", "z", "nx", "ny", "nz")),
            *(f"property uchar {name}" for name in ("red", "green", "blue", "alpha")),
            f"element face {face.size}",
            "property list uchar int vertex_indices",
            "end_header",
        ]
    )
    with open(path, "wb") as stream:
        stream.write(header.encode("ascii") + b"\n")
        stream.write(vertex.tobytes())
        stream.write(face.tobytes())
    return vertex.size, face.size


def peak_rss_mib() -> float:
    """High-water resident set size of this process image, in MiB.

    Reads ``VmHWM`` from /proc (Linux): unlike ``ru_maxrss``, it is not
    inherited across ``exec`` from the parent process.
    """
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def measure(path: Path, repeat: int) -> dict:
    """Run the three stages ``repeat`` times in this process; return timings and RSS."""
    sys.path.insert(0, str(REPO_ROOT))
    from workers.geometry.mesh_io import load_mesh, sniff
    from workers.geometry.mesh_stats import describe_mesh

    rss_after_imports = peak_rss_mib()
    runs = []
    for _ in range(repeat):
        started = time.perf_counter()
        sniff(path, "ply")
        sniffed = time.perf_counter()
        mesh = load_mesh(path, "ply")
        loaded = time.perf_counter()
        stats = describe_mesh(mesh.vertices, mesh.faces)
        described = time.perf_counter()
        runs.append(
            {
                "sniff_s": sniffed - started,
                "load_mesh_s": loaded - sniffed,
                "describe_mesh_s": described - loaded,
                "total_s": described - started,
            }
        )
        del mesh
    return {
        "runs": runs,
        "rss_after_imports_mib": rss_after_imports,
        "peak_rss_mib": peak_rss_mib(),
        "stats": stats._asdict(),
    }


def _run_child(*arguments: str) -> str:
    """Run this script in a fresh interpreter (clean memory accounting); return its stdout."""
    child = subprocess.run(
        [sys.executable, __file__, *arguments],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
    )
    if child.returncode != 0:
        sys.stderr.write(child.stderr)
        raise SystemExit(f"benchmark child {arguments[0]} failed with code {child.returncode}")
    return child.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--vertices", type=int, default=1_100_000, help="approximate vertex count")
    parser.add_argument("--repeat", type=int, default=3, help="runs in the measuring process")
    parser.add_argument("--keep", type=Path, help="write the PLY into this directory and keep it")
    parser.add_argument("--measure", type=Path, help=argparse.SUPPRESS)  # child-process modes
    parser.add_argument("--generate", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.measure:
        print(json.dumps(measure(args.measure, args.repeat)))
        return 0
    if args.generate:
        print(json.dumps(write_relief_ply(args.generate, args.vertices)))
        return 0

    with tempfile.TemporaryDirectory() as scratch:
        directory = args.keep or Path(scratch)
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / "bench_relief.ply"
        started = time.perf_counter()
        vertex_count, face_count = json.loads(
            _run_child("--generate", str(path), "--vertices", str(args.vertices))
        )
        size_mib = path.stat().st_size / 2**20
        print(
            f"generated {path} : {vertex_count:,} vertices, {face_count:,} faces, "
            f"{size_mib:.1f} MiB in {time.perf_counter() - started:.2f} s"
        )
        result = json.loads(_run_child("--measure", str(path), "--repeat", str(args.repeat)))

    print(f"{'run':>4} {'sniff':>9} {'load_mesh':>10} {'describe':>9} {'total':>8}")
    for number, run in enumerate(result["runs"], start=1):
        print(
            f"{number:>4} {run['sniff_s'] * 1e3:>7.2f}ms {run['load_mesh_s']:>9.3f}s "
            f"{run['describe_mesh_s']:>8.3f}s {run['total_s']:>7.3f}s"
        )
    best = min(result["runs"], key=lambda run: run["total_s"])
    print(f"best total: {best['total_s']:.3f} s")
    print(
        f"peak RSS: {result['peak_rss_mib']:.0f} MiB "
        f"(after imports: {result['rss_after_imports_mib']:.0f} MiB; file {size_mib:.0f} MiB)"
    )
    stats = result["stats"]
    print(
        f"stats: {stats['vertex_count']:,} vertices, {stats['face_count']:,} faces, "
        f"area {stats['surface_area']:.1f}, components {stats['component_count']}, "
        f"boundary edges {stats['boundary_edge_count']:,}, watertight {stats['is_watertight']}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
