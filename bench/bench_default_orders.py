"""Default orders on every mesh where a motif is found (issue 18): ``motif``, ``pieces`` and
``mould`` with no parameters, as a restorer's first request over HTTP would be.

Meshes: every patterned moulding and buck of the demo catalogue (``demo/records.py``,
generated as the demo uploads them), and the CAD-style pieces of ``synthetic/cad_ornament.py``.
Each is segmented by ``segment_motif``; the motif is rounded to float32 as its PLY file stores
it; then each product is made by ``fabricate`` exactly as the fabrication job calls it.
Reported: per product the share of meshes with a motif whose order succeeds, and each
refusal's message. Every part is checked beyond ``fabricate``'s own validation: watertight
with positive volume (trimesh), admesh 0.98 with every repair on must find nothing to repair
(``bench/check_prints_admesh.py``'s fields; skipped when admesh is not installed), and sliced
at 12 heights (trimesh sections) every layer must be closed loops. How the motif's front was
made (``info["front"]``: the scan's own triangles, a closed model's capped slab, or a height
field) is counted.

    python bench/bench_default_orders.py --json docs/bench/default_orders.json
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import trimesh

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from bench.check_prints_admesh import FIELDS, MUST_BE_ZERO  # noqa: E402
from demo.records import demo_catalogue  # noqa: E402
from synthetic import generate_moulding  # noqa: E402
from synthetic.cad_ornament import cad_set  # noqa: E402
from workers.geometry.fabrication.export import stl_bytes  # noqa: E402
from workers.geometry.fabrication.orders import Order, SourceSurface, fabricate  # noqa: E402
from workers.geometry.fabrication.solid import Solid, Unprintable  # noqa: E402
from workers.geometry.segmentation import segment_motif  # noqa: E402

PRODUCTS = ("motif", "pieces", "mould")


def meshes(only: str | None) -> list[tuple[str, np.ndarray, np.ndarray]]:
    out = []
    for item in demo_catalogue():
        if item.kind in ("moulding", "buck") and item.spec.pattern != "plain":
            scan = generate_moulding(item.spec)
            name = f"demo {item.filename} {item.spec.pattern} {item.kind}"
            out.append((name, scan.vertices, scan.faces))
    out += [(p.name, p.vertices, p.faces) for p in cad_set(poses=0)]
    return [m for m in out if only is None or only in m[0]]


def admesh_clean(solid: Solid) -> bool | None:
    """admesh finds nothing to repair (None: admesh is not installed)."""
    if shutil.which("admesh") is None:
        return None
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "part.stl"
        path.write_bytes(stl_bytes(solid))
        report = subprocess.run(["admesh", str(path)], capture_output=True, text=True).stdout
    found = {k: re.search(pattern, report) for k, pattern in FIELDS.items()}
    figures = {k: float(m.group(1)) if m else None for k, m in found.items()}
    return all(figures[k] == 0 for k in MUST_BE_ZERO)


def open_layers(mesh: trimesh.Trimesh, layers: int = 12) -> int:
    """Layers of 12 horizontal slices whose outline is not made of closed loops."""
    low, high = mesh.bounds[:, 2]
    bad = 0
    for z in np.linspace(low, high, layers + 2)[1:-1]:
        section = mesh.section(plane_origin=[0.0, 0.0, z], plane_normal=[0.0, 0.0, 1.0])
        if section is None or not all(np.allclose(loop[0], loop[-1]) for loop in section.discrete):
            bad += 1
    return bad


def order_one(source: SourceSurface, product: str) -> dict:
    tick = time.perf_counter()
    try:
        result = fabricate(source, Order(product=product))
    except Unprintable as refused:
        return {"ok": False, "message": str(refused), "seconds": time.perf_counter() - tick}
    seconds = time.perf_counter() - tick
    parts: list[dict] = []
    for part in result.parts:
        mesh = trimesh.Trimesh(part.solid.vertices, part.solid.faces, process=False)
        parts.append(
            {"name": part.solid.name, "role": part.role, "faces": len(part.solid.faces),
             "watertight": bool(mesh.is_watertight), "volume_mm3": float(mesh.volume),
             "admesh_clean": admesh_clean(part.solid), "open_layers": open_layers(mesh)}
        )  # fmt: skip
    good = all(
        p["watertight"] and p["volume_mm3"] > 0 and p["admesh_clean"] is not False
        and p["open_layers"] == 0
        for p in parts
    )  # fmt: skip
    front = result.summary.get("front")
    return {"ok": good, "front": front, "parts": parts, "seconds": seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", help="meshes whose name contains this")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = []
    for name, vertices, faces in meshes(args.only):
        found = segment_motif(vertices, faces)
        row: dict = {"mesh": name, "found": found.found, "path": found.path, "orders": {}}
        if found.found:
            motif = found.motif_vertices.astype(np.float32).astype(np.float64)
            between = tuple(float(p @ found.axis) for p, _ in found.planes)
            source = SourceSurface(motif, found.motif_faces, axis=found.axis, between=between)  # type: ignore[arg-type]
            for product in PRODUCTS:
                row["orders"][product] = order_one(source, product)
        rows.append(row)
        shown = " ".join(
            f"{p}={'ok' if o['ok'] else 'FAIL: ' + o.get('message', 'invalid part')[:90]}"
            for p, o in row["orders"].items()
        )
        print(f"{name:48} found={found.found!s:5} {shown}", flush=True)
    with_motif = [r for r in rows if r["found"]]
    summary: dict = {
        product: {
            "meshes_with_motif": len(with_motif),
            "succeeded": sum(r["orders"][product]["ok"] for r in with_motif),
            "refusals": [
                [r["mesh"], r["orders"][product].get("message")]
                for r in with_motif if not r["orders"][product]["ok"]
            ],
        }
        for product in PRODUCTS
    }  # fmt: skip
    fronts = Counter(r["orders"]["motif"].get("front") for r in with_motif)
    summary["motif_fronts"] = dict(fronts)
    for product in PRODUCTS:
        s = summary[product]
        print(f"{product}: {s['succeeded']} of {s['meshes_with_motif']} succeed")
    print(f"motif fronts: {dict(fronts)}")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
