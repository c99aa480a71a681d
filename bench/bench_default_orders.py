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

With ``--workshop`` the orders a workshop would place next run too, on the CAD pieces, one
demo moulding of each pattern and the three real scans of ``tests/data/real`` (ordered whole,
as a relief, since no motif is found on them): a 600 mm run with a 90° corner as pieces for a
250 × 210 × 210 mm printer, a mould with its box, and a two-part mould. The two odedstein
scans have no units and are unit-sized: they are taken as 400 mm at their largest (Laurana's
are millimetres).

    python bench/bench_default_orders.py --json docs/bench/default_orders.json
    python bench/bench_default_orders.py --workshop --json docs/bench/workshop_orders.json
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
from tests.support.real_data import DEMOSTHENES, LAURANA, LION  # noqa: E402
from workers.geometry.fabrication.export import stl_bytes  # noqa: E402
from workers.geometry.fabrication.orders import Order, SourceSurface, fabricate  # noqa: E402
from workers.geometry.fabrication.solid import Solid, Unprintable  # noqa: E402
from workers.geometry.mesh_io import format_from_filename, load_mesh  # noqa: E402
from workers.geometry.segmentation import segment_motif  # noqa: E402

SMALL_PRINTER = (250.0, 210.0, 210.0)
DEFAULT_ORDERS = {name: Order(product=name) for name in ("motif", "pieces", "mould")}
WORKSHOP_ORDERS = {
    "run 600 mm + 90° corner, 250x210x210 printer": Order(
        product="pieces", length_mm=600.0, corner_angle_deg=90.0, build_volume_mm=SMALL_PRINTER
    ),
    "mould with its box": Order(product="mould", mould_box=True),
    "two-part mould": Order(product="mould", mould_parts=2),
}


def meshes(only: str | None, workshop: bool) -> list[tuple[str, np.ndarray, np.ndarray]]:
    out = []
    patterns: set[str] = set()
    for item in demo_catalogue():
        if item.kind in ("moulding", "buck") and item.spec.pattern != "plain":
            if workshop and (item.kind != "moulding" or item.spec.pattern in patterns):
                continue  # one moulding of each pattern
            patterns.add(item.spec.pattern)
            scan = generate_moulding(item.spec)
            name = f"demo {item.filename} {item.spec.pattern} {item.kind}"
            out.append((name, scan.vertices, scan.faces))
    out += [(p.name, p.vertices, p.faces) for p in cad_set(poses=0)]
    if workshop:
        for path in (LAURANA, LION, DEMOSTHENES):
            loaded = load_mesh(path, format_from_filename(path.name))
            out.append((f"real {path.stem}", loaded.vertices, loaded.faces))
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


def order_one(source: SourceSurface, order: Order) -> dict:
    tick = time.perf_counter()
    try:
        result = fabricate(source, order)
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
    parser.add_argument("--workshop", action="store_true", help="the workshop's orders")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    orders = WORKSHOP_ORDERS if args.workshop else DEFAULT_ORDERS
    rows = []
    for name, vertices, faces in meshes(args.only, args.workshop):
        found = segment_motif(vertices, faces)
        row: dict = {"mesh": name, "found": found.found, "path": found.path, "orders": {}}
        source = None
        if found.found:
            motif = found.motif_vertices.astype(np.float32).astype(np.float64)
            between = tuple(float(p @ found.axis) for p, _ in found.planes)
            source = SourceSurface(motif, found.motif_faces, axis=found.axis, between=between)  # type: ignore[arg-type]
        elif name.startswith("real"):  # ordered whole: a relief with no period
            # the odedstein scans are unit-sized, without units: taken as 400 mm tall
            largest = float(np.ptp(vertices, axis=0).max())
            mm = 400.0 / largest if largest < 10 else 1.0
            source = SourceSurface(vertices, faces, mm_per_unit=mm)
            row["mm_per_unit"] = mm
            row["found"] = True  # counted: the order is placed
        if source is not None:
            for label, order in orders.items():
                if source.between is None and order.length_mm is not None:
                    continue  # a run needs a motif's period
                row["orders"][label] = order_one(source, order)
        rows.append(row)
        shown = " ".join(
            f"{p}={'ok' if o['ok'] else 'FAIL: ' + o.get('message', 'invalid part')[:90]}"
            for p, o in row["orders"].items()
        )
        print(f"{name:48} found={found.found!s:5} {shown}", flush=True)
    with_motif = [r for r in rows if r["found"]]
    summary: dict = {}
    for label in orders:
        placed = [r for r in with_motif if label in r["orders"]]
        summary[label] = {
            "placed": len(placed),
            "succeeded": sum(r["orders"][label]["ok"] for r in placed),
            "refusals": [
                [r["mesh"], r["orders"][label].get("message")]
                for r in placed if not r["orders"][label]["ok"]
            ],
        }  # fmt: skip
        print(f"{label}: {summary[label]['succeeded']} of {len(placed)} succeed")
    first = next(iter(orders))
    fronts = Counter(r["orders"][first].get("front") for r in with_motif if first in r["orders"])
    summary["fronts"] = dict(fronts)
    print(f"fronts: {dict(fronts)}")
    if args.json:
        args.json.write_text(json.dumps({"summary": summary, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
