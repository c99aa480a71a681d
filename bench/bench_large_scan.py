"""Peak memory and time of ingest and analysis of a 10 M-triangle scan (issue 16's ceiling).

Writes a binary STL of a relief on a regular grid (``--triangles``, default 10 M: about 500 MB,
the kind of file a structured-light scanner exports), then runs, each in a fresh Python
process so the peak RSS (``VmHWM``) belongs to that stage alone:

* **ingest**: ``load_mesh`` + ``describe_mesh``, what the ingest job does;
* **analysis**: ``load_mesh`` + ``analyse_mesh`` at the service's defaults, what the
  analysis job does.

    python bench/bench_large_scan.py [--triangles 10000000] [--json docs/bench/large_scan.json]
    python bench/bench_large_scan.py --base 4adf537    # also an earlier revision, same file

``--base`` checks the revision out in a temporary git worktree and runs the same stages with
its code on the same file, before this checkout's, so both are measured in one run.

Target: each stage <= 4 GiB peak RSS, ingest + analysis <= 120 s.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]
GIB = 1024**3

CHILD = r"""
import json, sys, time
sys.path.insert(0, {root!r})
stage, path = sys.argv[1], sys.argv[2]

def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM"):
            return int(line.split()[1]) * 1024

from workers.geometry.mesh_io import load_mesh
from workers.geometry.mesh_stats import describe_mesh
from workers.geometry.analysis import analyse_mesh
imported = hwm()
out = {{"imports_hwm": imported}}
start = time.perf_counter()
mesh = load_mesh(path, "stl")
out["load_s"] = time.perf_counter() - start
out["vertices"], out["faces"] = len(mesh.vertices), len(mesh.faces)
if stage == "ingest":
    start = time.perf_counter()
    describe_mesh(mesh.vertices, mesh.faces)
    out["describe_s"] = time.perf_counter() - start
else:
    start = time.perf_counter()
    analysis = analyse_mesh(mesh.vertices, mesh.faces)
    out["analyse_s"] = time.perf_counter() - start
    out["timings"] = analysis.summary["timings"]
out["hwm"] = hwm()
print(json.dumps(out))
"""


def write_relief_stl(path: Path, triangles: int) -> None:
    """A 2 m x 2 m relief (rosettes on a wavy ground) as a binary STL, written in slabs."""
    side = int(np.sqrt(triangles / 2)) + 1
    x = np.linspace(0.0, 2000.0, side)
    with open(path, "wb") as out:
        count = 2 * (side - 1) ** 2
        out.write(b"bench relief".ljust(80, b" ") + np.uint32(count).tobytes())
        record = np.dtype(
            [("n", "<f4", 3), ("a", "<f4", 3), ("b", "<f4", 3), ("c", "<f4", 3), ("s", "<u2")]
        )
        for row in range(side - 1):
            ys = x[row : row + 2]
            gx, gy = np.meshgrid(x, ys)
            z = 5 * np.sin(gx / 40) * np.cos(gy / 40) + 2 * np.sin(gx / 7 + gy / 11)
            p = np.stack([gx, gy, z], axis=-1)
            a, b, c, d = p[0, :-1], p[0, 1:], p[1, :-1], p[1, 1:]
            slab = np.zeros(2 * (side - 1), dtype=record)
            slab["a"][0::2], slab["b"][0::2], slab["c"][0::2] = a, b, d
            slab["a"][1::2], slab["b"][1::2], slab["c"][1::2] = a, d, c
            out.write(slab.tobytes())


def run(stage: str, path: Path, root: Path = REPO_ROOT) -> dict:
    child = CHILD.format(root=str(root))
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", child, stage, str(path)], capture_output=True, text=True
    )
    if done.returncode != 0:
        return {"error": done.stderr[-2000:], "wall_s": time.perf_counter() - start}
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["wall_s"] = time.perf_counter() - start
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--triangles", type=int, default=10_000_000)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--base", help="an earlier revision to measure side by side")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "relief.stl"
        start = time.perf_counter()
        write_relief_stl(path, args.triangles)
        print(f"wrote {path.stat().st_size / 1e6:.0f} MB in {time.perf_counter() - start:.0f} s")
        record: dict = {"triangles": args.triangles, "file_bytes": path.stat().st_size}
        roots = [("this checkout", REPO_ROOT)]
        if args.base:
            base_root = Path(tmp) / "base"
            subprocess.run(
                ["git", "-C", str(REPO_ROOT), "worktree", "add", "--detach", str(base_root),
                 args.base], check=True, capture_output=True,
            )  # fmt: skip
            roots.insert(0, (f"base {args.base}", base_root))
        try:
            for label, root in roots:
                record[label] = {stage: run(stage, path, root) for stage in ("ingest", "analysis")}
        finally:
            if args.base:
                subprocess.run(
                    ["git", "-C", str(REPO_ROOT), "worktree", "remove", "--force",
                     str(base_root)], check=False, capture_output=True,
                )  # fmt: skip
        for label, _ in roots:
            for stage, result in record[label].items():
                if "error" in result:
                    print(label, stage, "FAILED", result["error"])
                    continue
                print(
                    f"{label}, {stage}: peak RSS {result['hwm'] / GIB:.2f} GiB (imports "
                    f"{result['imports_hwm'] / GIB:.2f}), wall {result['wall_s']:.1f} s, "
                    + ", ".join(f"{k} {v}" for k, v in result.items() if k.endswith("_s"))
                    + (f", stages {result['timings']}" if "timings" in result else "")
                )
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
