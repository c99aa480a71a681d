"""Default orders on every mesh where a motif is found (issue 18): ``motif``, ``pieces`` and
``mould`` with no parameters, as a restorer's first request over HTTP would be.

Meshes: every patterned moulding and buck of the demo catalogue (``demo/records.py``,
generated as the demo uploads them), and the CAD-style pieces of ``synthetic/cad_ornament.py``.
Each is segmented by ``segment_motif``; the motif is rounded to float32 as its PLY file stores
it; then each product is made by ``fabricate`` exactly as the fabrication job calls it.
Reported: per product the share of meshes with a motif whose order succeeds, every part
watertight with positive volume (``fabricate`` validates each part), and each refusal's
message.

    python bench/bench_default_orders.py --json docs/bench/default_orders.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from demo.records import demo_catalogue  # noqa: E402
from synthetic import generate_moulding  # noqa: E402
from synthetic.cad_ornament import cad_set  # noqa: E402
from workers.geometry.fabrication.orders import Order, SourceSurface, fabricate  # noqa: E402
from workers.geometry.fabrication.solid import Unprintable  # noqa: E402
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


def order_one(source: SourceSurface, product: str) -> dict:
    tick = time.perf_counter()
    try:
        result = fabricate(source, Order(product=product))
    except Unprintable as refused:
        return {"ok": False, "message": str(refused), "seconds": time.perf_counter() - tick}
    parts = []
    for part in result.parts:
        mesh = trimesh.Trimesh(part.solid.vertices, part.solid.faces, process=False)
        parts.append(
            {"role": part.role, "faces": len(part.solid.faces),
             "watertight": bool(mesh.is_watertight), "volume_mm3": float(mesh.volume)}
        )  # fmt: skip
    good = all(p["watertight"] and p["volume_mm3"] > 0 for p in parts)
    return {"ok": good, "parts": parts, "seconds": time.perf_counter() - tick}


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
    summary = {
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
    for product, s in summary.items():
        print(f"{product}: {s['succeeded']} of {s['meshes_with_motif']} succeed")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
