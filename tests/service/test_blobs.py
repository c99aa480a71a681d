"""Garbage collection of the blob store: unreferenced old blobs go, everything else stays."""

from __future__ import annotations

import os
import subprocess
import sys
import time

from service.blobs import BlobStore
from tests.support import meshes
from tests.support.serve import REPO_ROOT


def test_gc_removes_only_old_unreferenced_blobs(client, auth, settings, stack, tmp_path) -> None:  # type: ignore[no-untyped-def]
    store = BlobStore(settings.blob_root)
    path = meshes.write_ply(tmp_path / "kept.ply", *meshes.box_mesh())
    with open(path, "rb") as f:
        kept = client.post("/scans", headers=auth("curator"), files={"file": ("k.ply", f)}).json()
    orphan = store.put_bytes(b"left behind by a crash")
    young_orphan = store.put_bytes(b"an upload about to commit")
    an_hour_ago = time.time() - 7200
    for sha in (kept["sha256"], orphan):
        os.utime(store.path(sha), (an_hour_ago, an_hour_ago))
    result = subprocess.run(
        [sys.executable, "-m", "service.cli", "blobs", "gc"],
        env=stack.child_env(),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "removed 1 unreferenced blob(s)" in result.stdout
    assert not store.exists(orphan)
    assert store.exists(kept["sha256"]) and store.exists(young_orphan)
    assert client.get(f"/scans/{kept['id']}/file").content == path.read_bytes()
