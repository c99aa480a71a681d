"""Public scans of heritage objects, copied byte for byte into tests/data/real/ (its
README gives each file's source and licence; keep that attribution with derived files)."""

from __future__ import annotations

import json
from pathlib import Path

REAL_DATA = Path(__file__).resolve().parent.parent / "data" / "real"
LAURANA = REAL_DATA / "3dhop_laurana.ply"  # 25,160 vertices / 50,000 faces, binary PLY
LION = REAL_DATA / "odedstein_lionstatue.obj"  # 31,825 / 63,338
DEMOSTHENES = REAL_DATA / "odedstein_demosthenes_lowres.obj"  # 8,394 / 16,719
#: file name -> its rights as a scan upload's fields (licence, rights_holder, credit_line)
REAL_RIGHTS: dict[str, dict[str, str]] = {
    name: rights
    for name, rights in json.loads((REAL_DATA / "rights.json").read_text()).items()
    if not name.startswith("_")
}
