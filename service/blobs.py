"""Content-addressed blob store on a local (or shared network) directory.

A blob's name is the SHA-256 of its bytes, so identical uploads share one file and a
reader can verify what it got. Writes go to a staging file first and are moved into
place atomically: a crash leaves at most a stray staging file, never a partial blob.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
import time
import uuid
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

CHUNK_BYTES = 1024 * 1024
_SHA256 = re.compile(r"^[0-9a-f]{64}$")
_QUERY_NAME = re.compile(r"^[0-9a-f]{32}\.[a-z0-9]{1,8}$")


class StagedBlob:
    """Bytes being written and hashed; ``commit`` moves them into the store."""

    def __init__(self, store: BlobStore) -> None:
        self._store = store
        fd, name = tempfile.mkstemp(dir=store.staging_dir, prefix="upload-")
        self.path = Path(name)
        self._file: BinaryIO = os.fdopen(fd, "wb")
        self._hash = hashlib.sha256()
        self.size = 0

    def write(self, chunk: bytes | memoryview) -> None:
        self._file.write(chunk)
        self._hash.update(chunk)
        self.size += len(chunk)

    def head(self, length: int) -> bytes:
        self._file.flush()
        with open(self.path, "rb") as f:
            return f.read(length)

    @property
    def sha256(self) -> str:
        return self._hash.hexdigest()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()

    def commit(self) -> bool:
        """Move into the store. Returns False when the blob was already there."""
        self.close()
        return self._store._adopt(self.path, self.sha256)

    def discard(self) -> None:
        if not self._file.closed:
            self._file.close()
        self.path.unlink(missing_ok=True)


class BlobStore:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.staging_dir = self.root / "staging"
        self.staging_dir.mkdir(parents=True, exist_ok=True)

    def path(self, sha256: str) -> Path:
        if not _SHA256.match(sha256):
            raise ValueError(f"not a SHA-256 hex digest: {sha256!r}")
        return self.root / "sha256" / sha256[:2] / sha256[2:4] / sha256

    def exists(self, sha256: str) -> bool:
        return self.path(sha256).is_file()

    def writable(self) -> str:
        """``ok`` when a file can be written where uploads are staged, else the system's
        reason (never the path)."""
        try:
            fd, name = tempfile.mkstemp(dir=self.staging_dir, prefix="health-")
            try:
                os.write(fd, b"ok")
            finally:
                os.close(fd)
                os.unlink(name)
        except OSError as exc:
            return f"not writable: {os.strerror(exc.errno) if exc.errno else type(exc).__name__}"
        return "ok"

    def stage(self) -> StagedBlob:
        return StagedBlob(self)

    def put_bytes(self, data: bytes) -> str:
        return self._put_chunks([data])

    def put_file(self, source: Path) -> str:
        with open(source, "rb") as f:
            return self._put_chunks(iter(lambda: f.read(CHUNK_BYTES), b""))

    def _put_chunks(self, chunks: Iterable[bytes]) -> str:
        staged = self.stage()
        try:
            for chunk in chunks:
                staged.write(chunk)
            staged.commit()
        except BaseException:
            staged.discard()
            raise
        return staged.sha256

    def stored(self) -> Iterator[tuple[str, Path]]:
        """Every blob in the store: (sha256, path)."""
        for path in (self.root / "sha256").glob("*/*/*"):
            if _SHA256.match(path.name):
                yield path.name, path

    def collect_garbage(
        self,
        in_use: Callable[[set[str]], set[str]],
        *,
        older_than_seconds: float = 3600.0,
        live_queries: Callable[[], set[str]] = set,
    ) -> list[str]:
        """Delete blobs no row refers to, stale staging files and search meshes no live
        search will read (``live_queries``: their names); returns the hashes removed.

        Only files older than ``older_than_seconds`` go: an upload moves its blob into place a
        moment before its row commits, and that blob must not be taken for garbage.
        """
        cutoff = time.time() - older_than_seconds
        old = {sha: path for sha, path in self.stored() if path.stat().st_mtime < cutoff}
        orphans = sorted(set(old) - in_use(set(old)))
        for sha in orphans:
            old[sha].unlink(missing_ok=True)
        for staged in self.staging_dir.iterdir():
            if staged.stat().st_mtime < cutoff:
                staged.unlink(missing_ok=True)
        queries = self.root / "queries"
        if queries.is_dir():
            old_queries = [p for p in queries.iterdir() if p.stat().st_mtime < cutoff]
            keep = live_queries() if old_queries else set()
            for path in old_queries:
                if path.name not in keep:
                    path.unlink(missing_ok=True)
        return orphans

    def delete(self, sha256: str) -> None:
        self.path(sha256).unlink(missing_ok=True)

    # A search's query mesh is kept apart from the content-addressed files: it is deleted
    # once analysed, which must never take a scan's identical blob with it.

    def keep_query(self, staged: StagedBlob, suffix: str) -> str:
        """Move a staged upload to the query area; returns its name there."""
        staged.close()
        name = f"{uuid.uuid4().hex}.{suffix}"
        target = self.query_path(name)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged.path, target)
        return name

    def query_path(self, name: str) -> Path:
        if not _QUERY_NAME.match(name):
            raise ValueError(f"not a query file name: {name!r}")
        return self.root / "queries" / name

    def drop_query(self, name: str) -> None:
        self.query_path(name).unlink(missing_ok=True)

    def _adopt(self, staged_path: Path, sha256: str) -> bool:
        final = self.path(sha256)
        if final.exists():
            staged_path.unlink(missing_ok=True)
            return False
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged_path, final)
        return True
