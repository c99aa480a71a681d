"""SIFT flow side by side with Ce Liu's reference ``BPFlow`` on the same SIFT images.

The reference is not part of this repository (its licence and the tool library's rules
keep it out): build it yourself from Ce Liu's SIFT flow package (``BPFlow.cpp``,
``Stochastic.cpp``, single thread, ``-O3``) with a small ``main`` that reads the file
format below, runs ``SIFTflowc2f.m``'s coarse-to-fine loop (``mexDiscreteFlow`` at each
level) and writes the finest flow; pass its path as ``--reference``.

Both sides get **the same SIFT pyramids** (ours: :func:`dense_sift`, :func:`sift_pyramid`)
so the comparison is of the optimiser alone, and both flows are scored by one function
(:func:`flow_energy`, the outside cost of our result at the finest level). Timings are of
the BP alone (the reference's own clock inside its process; ours around
``_flow_from_sift``), best of ``--repeats``, numba on **one thread** (per core); dense SIFT
is timed apart. The pairs are the product's real input: rendered 256² and 128² best views of
generator mouldings and of the three real scans in ``tests/data/real``, the normalised strips
``siftflow_rerank`` aligns, and two textures as a control.

Reference file format (little-endian): int32[8] = levels, top window, window, top
iterations, iterations, windows grow below the top (wsize + level), hierarchy (-1: the
reference's ``nlevels - i``), channels; float64[3] = alpha, d, gamma (quantised scale,
finest level); per level, finest first: int32[4] = h1, w1, h2, w2, then uint8 SIFT images
1 and 2. Output: int32[2] = h, w; int32 u (h, w); int32 v (h, w); float64 seconds.

    python bench/bench_siftflow_reference.py --reference /path/to/harness \
        [--json docs/bench/siftflow_reference.json] [--repeats 3] [--quick]
"""

from __future__ import annotations

import argparse
import inspect
import json
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import workers.geometry.siftflow as sf  # noqa: E402
from workers.geometry.siftflow.flow import _effective_levels, _flow_from_sift  # noqa: E402

QUANT = 255.0
# the reference demo's parameters (SIFTflow demo.m), unit scale; iterations in BP_S passes
REFERENCE = {"alpha": 2.0, "d": 40.0, "eta": 0.005, "levels": 4, "top_window": 10, "window": 2}
# ours: sift_flow's defaults, as the service runs it (an iteration is about 4 BP_S passes)
OURS = {
    name: p.default
    for name, p in inspect.signature(sf.sift_flow).parameters.items()
    if p.kind is p.KEYWORD_ONLY and name not in REFERENCE and name != "cell_size"
}
REFERENCE_TOP_PASSES = 60
REFERENCE_PASSES = 30


def write_reference_input(path: Path, p1: list, p2: list, *, grow: bool, hierarchy: int) -> None:
    with path.open("wb") as f:
        header = (
            len(p1),
            REFERENCE["top_window"],
            REFERENCE["window"],
            REFERENCE_TOP_PASSES,
            REFERENCE_PASSES,
            int(grow),
            hierarchy,
            p1[0].shape[2],
        )
        f.write(struct.pack("<8i", *header))
        f.write(
            struct.pack(
                "<3d",
                REFERENCE["alpha"] * QUANT,
                REFERENCE["d"] * QUANT,
                REFERENCE["eta"] * QUANT,
            )
        )
        for a, b in zip(p1, p2, strict=True):
            f.write(struct.pack("<4i", a.shape[0], a.shape[1], b.shape[0], b.shape[1]))
            f.write(np.ascontiguousarray(a, np.uint8).tobytes())
            f.write(np.ascontiguousarray(b, np.uint8).tobytes())


def run_reference(exe: str, s1: np.ndarray, s2: np.ndarray, *, grow: bool, hierarchy: int):
    nlev = _effective_levels(s1.shape, s2.shape, REFERENCE["levels"])
    p1, p2 = sf.sift_pyramid(s1, nlev), sf.sift_pyramid(s2, nlev)
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "in.bin", Path(tmp) / "out.bin"
        write_reference_input(src, p1, p2, grow=grow, hierarchy=hierarchy)
        subprocess.run([exe, str(src), str(out)], check=True, capture_output=True)
        raw = out.read_bytes()
    h, w = struct.unpack("<2i", raw[:8])
    n = h * w
    u = np.frombuffer(raw[8 : 8 + 4 * n], np.int32).reshape(h, w)
    v = np.frombuffer(raw[8 + 4 * n : 8 + 8 * n], np.int32).reshape(h, w)
    (secs,) = struct.unpack("<d", raw[8 + 8 * n :])
    return u.astype(np.int64), v.astype(np.int64), secs


def ours(s1: np.ndarray, s2: np.ndarray, **kw):
    t0 = time.perf_counter()
    r = _flow_from_sift(s1, s2, **{**REFERENCE, **OURS, **kw})
    return r, time.perf_counter() - t0


# --------------------------------------------------------------------------- pairs


def texture_pairs(n: int) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from bench.bench_siftflow import piecewise_pair, shifted_pair

    return {
        f"texture shift {n}": shifted_pair(n, 3, -2),
        f"texture piecewise {n}": piecewise_pair(n),
    }


def rendered_views(size: int, quick: bool) -> dict[str, np.ndarray]:
    from synthetic import MouldingSpec, generate_moulding
    from workers.geometry.analysis import analyse_mesh
    from workers.geometry.mesh_io.load import load_mesh
    from workers.geometry.views import render_best_view

    meshes = {}
    specs = [("egg-and-dart", 0, 80.0), ("egg-and-dart", 1, 60.0), ("fret", 0, 80.0)]
    if not quick:
        specs += [("leaf", 2, 70.0), ("guilloche", 3, 90.0)]
    for pattern, seed, period in specs:
        g = generate_moulding(
            MouldingSpec(pattern=pattern, seed=seed, period_mm=period, target_vertices=20_000)
        )
        meshes[f"{pattern} s{seed}"] = (g.vertices, g.faces)
    if not quick:
        real = ROOT / "tests" / "data" / "real"
        for name in ("odedstein_lionstatue.obj", "3dhop_laurana.ply"):
            mesh = load_mesh(real / name, name.rsplit(".", 1)[1])
            meshes[name.split(".")[0]] = (mesh.vertices, mesh.faces)
    views = {}
    for name, (vertices, faces) in meshes.items():
        # the analysis chooses the up axis and the best view as the service does
        best = analyse_mesh(vertices, faces, view_size=size).best
        views[name] = render_best_view(vertices, faces, best.camera, size=size)
    return views


def view_pairs(views: dict[str, np.ndarray], size: int, strips: bool):
    from workers.geometry.retrieval import normalised_view

    names = list(views)
    pairs = {}
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            a, b = views[names[i]], views[names[j]]
            if strips:
                a, b = normalised_view(a), normalised_view(b)
            kind = "strip" if strips else f"view {size}"
            pairs[f"{kind}: {names[i]} / {names[j]}"] = (a, b)
    return pairs


# --------------------------------------------------------------------------- run


def compare(name: str, im1, im2, exe: str, repeats: int, variants: dict) -> dict:
    s1, s2 = sf.dense_sift(im1), sf.dense_sift(im2)
    t_sift = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        sf.dense_sift(im1), sf.dense_sift(im2)
        t_sift = min(t_sift, time.perf_counter() - t0)
    ref_u = ref_v = None
    ref_t = np.inf
    for _ in range(repeats):
        ref_u, ref_v, secs = run_reference(exe, s1, s2, grow=True, hierarchy=-1)
        ref_t = min(ref_t, secs)
    row: dict = {"pair": name, "shape": list(im1.shape), "dense_sift_s": t_sift}
    row["reference_s"] = ref_t
    for label, kw in variants.items():
        best_t = np.inf
        for _ in range(repeats):
            r, t = ours(s1, s2, **kw)
            best_t = min(best_t, t)
        oc = r.outside_cost
        e_ours = sf.flow_energy(s1, s2, r.u, r.v, outside_cost=oc)
        e_ref = sf.flow_energy(s1, s2, ref_u, ref_v, outside_cost=oc)
        agree = float(np.mean((r.u == ref_u) & (r.v == ref_v)))
        row[label] = {
            "s": best_t,
            "speedup_vs_reference": ref_t / best_t,
            "energy": e_ours,
            "reference_energy": e_ref,
            "energy_gap": e_ours / e_ref - 1.0,
            "flow_agreement": agree,
        }
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reference", required=True, help="the harness built from BPFlow.cpp")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--threads", type=int, default=1, help="numba threads for ours")
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    variants = {
        "default": {},
        # the defaults before issue 17: fixed windows, no multigrid, 8 (15 at the top) iterations
        "before": {"window_growth": 0, "multigrid": False, "iterations": 8, "top_iterations": 15},
    }
    pairs: dict = {}
    for size in (128,) if args.quick else (128, 256):
        pairs.update(texture_pairs(size))
        views = rendered_views(size, args.quick)
        pairs.update(view_pairs(views, size, strips=False))
        if size == 256:
            pairs.update(view_pairs(views, size, strips=True))
    # warm numba up on the first pair
    first = next(iter(pairs.values()))
    ours(sf.dense_sift(first[0]), sf.dense_sift(first[1]))
    rows = []
    for name, (a, b) in pairs.items():
        row = compare(name, a, b, args.reference, args.repeats, variants)
        rows.append(row)
        cells = "  ".join(
            f"{k}: {v['s']:.3f}s x{v['speedup_vs_reference']:.2f} "
            f"gap {100 * v['energy_gap']:+.2f}% agree {100 * v['flow_agreement']:.0f}%"
            for k, v in row.items()
            if isinstance(v, dict)
        )
        print(f"{name:<60} ref {row['reference_s']:.3f}s  {cells}", flush=True)
    summary = summarise(rows, variants)
    for line in summary:
        print(line)
    if args.json:
        meta = {"threads": args.threads, "repeats": args.repeats, "variants": variants}
        record = {"meta": meta, "summary": summary, "rows": rows}
        args.json.write_text(json.dumps(record, indent=1) + "\n")


def category(row: dict) -> str:
    """texture, ornament (two generator mouldings), real (a real scan in the pair), strip."""
    name = row["pair"]
    size = f"{row['shape'][0]}x{row['shape'][1]}" if not name.startswith("strip") else "strips"
    if name.startswith("texture"):
        kind = "texture"
    elif "odedstein" in name or "3dhop" in name:
        kind = "with a real scan"
    else:
        kind = "ornament"
    return f"{kind} {size}"


def summarise(rows: list[dict], variants: dict) -> list[str]:
    groups: dict[str, list[dict]] = {}
    for row in rows:
        groups.setdefault(category(row), []).append(row)
    lines = []
    for name, members in groups.items():
        for label in variants:
            speed = np.array([r[label]["speedup_vs_reference"] for r in members])
            gap = 100 * np.array([r[label]["energy_gap"] for r in members])
            agree = 100 * np.array([r[label]["flow_agreement"] for r in members])
            lines.append(
                f"{name:<28} {label:<8} n={len(members):<3} speed-up median x{np.median(speed):.2f}"
                f" min x{speed.min():.2f}; energy gap median {np.median(gap):+.2f}%"
                f" max {gap.max():+.2f}%; flows agree median {np.median(agree):.0f}%"
            )
    return lines


if __name__ == "__main__":
    main()
