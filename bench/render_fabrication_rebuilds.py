"""Pictures of the parts issue 18 made printable, to look at:
``docs/images/fabrication-rebuilds.png``.

Rows: two demo mouldings whose own triangles cross (resampled as height fields), a CAD
arcade and a CAD rosette row (capped slabs). Columns: the default motif, then the master and
the two halves of a two-part mould. Each tile is the part's preview as a job stores it
(``export.preview_png``: from the front and above, its size in mm below).

    python bench/render_fabrication_rebuilds.py
"""

from __future__ import annotations

import io
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from demo.records import demo_catalogue  # noqa: E402
from synthetic import generate_moulding  # noqa: E402
from synthetic.cad_ornament import cad_ornament  # noqa: E402
from workers.geometry.fabrication.export import preview_png  # noqa: E402
from workers.geometry.fabrication.orders import Order, SourceSurface, fabricate  # noqa: E402
from workers.geometry.segmentation import segment_motif  # noqa: E402

TILE = 320
OUT = REPO_ROOT / "docs/images/fabrication-rebuilds.png"


def _source(vertices: np.ndarray, faces: np.ndarray) -> SourceSurface:
    found = segment_motif(vertices, faces)
    assert found.found, found.message
    motif = found.motif_vertices.astype(np.float32).astype(np.float64)
    between = tuple(float(p @ found.axis) for p, _ in found.planes)
    return SourceSurface(motif, found.motif_faces, axis=found.axis, between=between)  # type: ignore[arg-type]


def _demo(filename: str) -> SourceSurface:
    scan = generate_moulding(next(i for i in demo_catalogue() if i.filename == filename).spec)
    return _source(scan.vertices, scan.faces)


def _cad(family: str) -> SourceSurface:
    piece = cad_ornament(family, 5, 40.0)
    return _source(piece.vertices, piece.faces)


def main() -> None:
    cases = {
        "demo jack-0021 anthemion": _demo("jack-0021.ply"),
        "demo jack-0008 bead-and-reel": _demo("jack-0008.ply"),
        "CAD arcade": _cad("arcade"),
        "CAD rosettes": _cad("rosette"),
    }
    rows = []
    for label, source in cases.items():
        motif = fabricate(source, Order(product="motif"))
        mould = fabricate(source, Order(product="mould", mould_parts=2))
        parts = [motif.parts[0].solid] + [p.solid for p in mould.parts][:3]
        rows.append((f"{label}: {motif.summary['front']}", parts))
        print(label, motif.summary["front"], [p.name for p in parts])
    sheet = Image.new("RGB", (4 * TILE, len(rows) * (TILE + 40)), "white")
    draw = ImageDraw.Draw(sheet)
    for r, (caption, parts) in enumerate(rows):
        top = r * (TILE + 40)
        draw.text((6, top + 4), caption, fill="black")
        for c, solid in enumerate(parts):
            tile = Image.open(io.BytesIO(preview_png(solid, size=TILE))).convert("RGB")
            sheet.paste(tile, (c * TILE, top + 20))
            draw.text((c * TILE + 6, top + 22), solid.name, fill="black")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(OUT, optimize=True)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
