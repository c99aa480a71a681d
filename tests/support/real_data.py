"""Public scans of heritage objects, copied byte for byte into tests/data/real/ (its
README gives each file's source and licence; keep that attribution with derived files)."""

from __future__ import annotations

from pathlib import Path

REAL_DATA = Path(__file__).resolve().parent.parent / "data" / "real"
LAURANA = REAL_DATA / "3dhop_laurana.ply"  # 25,160 vertices / 50,000 faces, binary PLY
LION = REAL_DATA / "odedstein_lionstatue.obj"  # 31,825 / 63,338
DEMOSTHENES = REAL_DATA / "odedstein_demosthenes_lowres.obj"  # 8,394 / 16,719
