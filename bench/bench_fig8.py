"""Fig. 8 of seed 001 as numbers, for both readings of Algorithm 1, side by side in one run.

For each reading (``workers.geometry.saliency.READINGS``):

* **Fig. 8**: Spearman of the full-mesh saliency against the saliency of a 10 % QSlim
  simplification mapped back (``bench_simplification.measure``), over every generator pattern,
  a mould and the real scans. Targets: median >= 0.9, worst >= 0.8.
* **Flat jittered sheet**: coefficient of variation over the interior (target <= 0.05), and the
  largest value relative to the same sheet's mean saliency once bent (a saliency that is
  zero everywhere on the flat sheet has CV 0/0; the ratio says how zero it is).
* **Bent sheet**: mean saliency in the bend over the mean on the flat parts (should be >> 1).
* **Ornament first**: AUC of "ornament band vs. plain members" on each generator pattern
  (the masks of ``bench_saliency._masks``); the target is "no worse than the literal reading".
* **Geometry or triangulation**: for the default reading, the full mesh's vertices projected
  onto the simplified surface (same triangles, the simplified geometry) against the full mesh
  ("geometry"), and against the simplification ("triangulation"): which of the two changes
  the saliency.
* **Cost**: wall time at 1.1 M vertices (``--large``), every reading in the same process; for
  the diffusion reading also the direct solve at full resolution (no clustering), and the
  Spearman of the served result against it.

    python bench/bench_fig8.py --json docs/bench/fig8.json [--large]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

REPO_ROOT = Path(__file__).resolve().parents[1]
for entry in (REPO_ROOT, REPO_ROOT / "bench"):
    if str(entry) not in sys.path:
        sys.path.insert(0, str(entry))

from bench_saliency import _auc, _masks  # noqa: E402
from bench_simplification import measure, meshes  # noqa: E402

from synthetic import PATTERNS, MouldingSpec, generate_moulding  # noqa: E402
from synthetic.sheets import bent, interior, jittered_sheet  # noqa: E402
from workers.geometry.diffusion_saliency import diffusion_saliency  # noqa: E402
from workers.geometry.saliency import DEFAULT_READING, READINGS, mesh_saliency  # noqa: E402
from workers.geometry.simplify import map_to_vertices, simplify  # noqa: E402


def project(points: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Each point moved to the closest point of the nearest of 8 faces (by centroid)."""
    from scipy.spatial import cKDTree
    from trimesh.triangles import closest_point

    k = min(8, len(f))
    near = np.asarray(cKDTree(v[f].mean(axis=1)).query(points, k=k, workers=-1)[1])
    near = near.reshape(len(points), k)
    on = closest_point(v[f][near.ravel()], np.repeat(points, k, axis=0)).reshape(-1, k, 3)
    squared = ((on - np.asarray(points)[:, None]) ** 2).sum(axis=2)
    return on[np.arange(len(points)), squared.argmin(axis=1)]


def geometry_or_triangulation(vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Spearman of the default reading: full vs projected (geometry), projected vs simplified."""
    small_v, small_f = simplify(vertices, faces, target_faces=max(4, len(faces) // 10))
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.ravel()] = True
    full = mesh_saliency(vertices, faces)
    projected = mesh_saliency(project(vertices, small_v, small_f), faces)
    small = map_to_vertices(mesh_saliency(small_v, small_f), small_v, vertices)
    return dict(
        geometry=float(spearmanr(full[used], projected[used])[0]),
        triangulation=float(spearmanr(projected[used], small[used])[0]),
    )


def sheets(reading: str) -> dict:
    v, f = jittered_sheet(80)
    flat = mesh_saliency(v, f, reading=reading)
    curved = mesh_saliency(bent(v), f, reading=reading)
    inside = interior(v)
    x = v[:, 0]
    bend = (np.abs(x - 0.5) < 0.05) & interior(v, 0.1)
    plain = (np.abs(x - 0.5) > 0.3) & interior(v, 0.1)
    mean = float(flat[inside].mean())
    return dict(
        flat_cv=float(flat[inside].std() / mean) if mean > 0 else None,
        flat_max_over_bent_mean=float(np.abs(flat[inside]).max() / curved[inside].mean()),
        bend_over_flat_parts=float(curved[bend].mean() / max(curved[plain].mean(), 1e-300)),
    )


def ornament(reading: str, vertices: int) -> dict:
    out = {}
    for pattern in [p for p in PATTERNS if p != "plain"]:
        v, f, (orn, plain) = _masks("moulding", vertices, pattern)
        s = mesh_saliency(v, f, reading=reading)
        out[pattern] = _auc(s[orn], s[plain])
    v, f, (orn, rims) = _masks("mould", vertices, "egg-and-dart")
    s = mesh_saliency(v, f, reading=reading)
    out["mould: egg-and-dart (rims)"] = _auc(s[orn], s[rims])
    return out


def _large_moulding():  # type: ignore[no-untyped-def]
    return generate_moulding(MouldingSpec(pattern="egg-and-dart", target_vertices=1_100_000))


def _high_water_kib() -> int:
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss across exec, so a child started by a
    # big parent would report the parent's peak
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
    raise RuntimeError("no VmHWM in /proc/self/status")


def peak_growth(reading: str, mesh: Path) -> float:
    """GiB the reading adds to the peak RSS of a fresh process that loaded the mesh (.npz)."""
    with np.load(mesh) as stored:
        vertices, faces = stored["vertices"], stored["faces"]
    mesh_saliency(vertices[:3], np.array([[0, 1, 2]]), reading=reading)  # compile first
    before = _high_water_kib()
    mesh_saliency(vertices, faces, reading=reading)
    return (_high_water_kib() - before) / 2**20


def large(repeat: int) -> dict:
    import subprocess
    import tempfile

    g = _large_moulding()
    out: dict = {"vertices": int(len(g.vertices))}
    for reading in READINGS:
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            mesh_saliency(g.vertices, g.faces, reading=reading)
            times.append(time.perf_counter() - start)
        out[reading] = times
    served = mesh_saliency(g.vertices, g.faces)
    start = time.perf_counter()
    direct = diffusion_saliency(g.vertices, g.faces, direct_vertices=len(g.vertices))
    out["diffusion_direct_s"] = time.perf_counter() - start
    out["diffusion_served_vs_direct_spearman"] = float(spearmanr(served, direct)[0])
    with tempfile.TemporaryDirectory() as scratch:
        stored = Path(scratch) / "mesh.npz"
        np.savez(stored, vertices=g.vertices, faces=g.faces)
        out["peak_growth_gib"] = {
            reading: float(
                subprocess.run(
                    [sys.executable, __file__, "--peak", reading, "--peak-mesh", str(stored)],
                    check=True, capture_output=True, text=True,
                ).stdout.split()[-1]
            )
            for reading in READINGS
        }  # fmt: skip
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--moulding-vertices", type=int, default=60_000)
    parser.add_argument("--large", action="store_true", help="also time 1.1 M vertices")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", type=Path)
    parser.add_argument("--peak", choices=READINGS, help="(internal) print one peak growth")
    parser.add_argument("--peak-mesh", type=Path, help="(internal) the mesh for --peak")
    args = parser.parse_args()
    if args.peak:
        print(peak_growth(args.peak, args.peak_mesh))
        return
    warm = generate_moulding(MouldingSpec(target_vertices=1_000))
    for reading in READINGS:
        mesh_saliency(warm.vertices, warm.faces, reading=reading)

    record: dict = {"fig8": [], "sheets": {}, "ornament_auc": {}}
    print(
        "| mesh | vertices | "
        + " | ".join(f"Spearman ({r})" for r in READINGS)
        + f" | {DEFAULT_READING}: geometry | {DEFAULT_READING}: triangulation |"
    )
    print("|---|---|" + "---|" * (len(READINGS) + 2))
    scores: dict[str, list[float]] = {r: [] for r in READINGS}
    for name, vertices, faces in meshes(args.moulding_vertices):
        row = {"mesh": name, "vertices": int(len(vertices))}
        for reading in READINGS:
            row[reading] = measure(name, vertices, faces, 0.1, {"reading": reading})["spearman"]
            scores[reading].append(row[reading])
        row.update(geometry_or_triangulation(vertices, faces))
        record["fig8"].append(row)
        cells = " | ".join(f"{row[r]:.3f}" for r in [*READINGS, "geometry", "triangulation"])
        print(f"| {name} | {len(vertices):,} | {cells} |", flush=True)
    for reading in READINGS:
        s = scores[reading]
        print(f"{reading}: median {statistics.median(s):.3f}, worst {min(s):.3f}")
        record[f"fig8_{reading}"] = {"median": statistics.median(s), "worst": min(s)}

    print("\n| reading | flat CV | flat max / bent mean | bend / flat parts |")
    print("|---|---|---|---|")
    for reading in READINGS:
        r = record["sheets"][reading] = sheets(reading)
        cv = "0/0" if r["flat_cv"] is None else f"{r['flat_cv']:.3f}"
        print(
            f"| {reading} | {cv} | {r['flat_max_over_bent_mean']:.2e} "
            f"| {r['bend_over_flat_parts']:.2f} |"
        )

    print("\n| pattern | " + " | ".join(f"AUC ({r})" for r in READINGS) + " |")
    print("|---|" + "---|" * len(READINGS))
    aucs = {r: ornament(r, 40_000) for r in READINGS}
    record["ornament_auc"] = aucs
    for pattern in aucs[READINGS[0]]:
        print(f"| {pattern} | " + " | ".join(f"{aucs[r][pattern]:.3f}" for r in READINGS) + " |")

    if args.large:
        record["large"] = large(args.repeat)
        print(
            "\n1.1 M vertices, wall s: "
            + ", ".join(f"{r} median {statistics.median(record['large'][r]):.2f}" for r in READINGS)
            + f"; diffusion direct {record['large']['diffusion_direct_s']:.1f} s, served vs direct"
            f" Spearman {record['large']['diffusion_served_vs_direct_spearman']:.3f}"
            + "; peak RSS growth GiB: "
            + ", ".join(f"{r} {g:.2f}" for r, g in record["large"]["peak_growth_gib"].items())
        )
    if args.json:
        args.json.write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
