"""The embedded store of ``heritage serve`` as a child process on a private Unix socket."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import httpx

from service.rdf.child import StoreChild
from service.rdf.endpoints import DATASETS_PATH, SOCKET_BASE_URL, socket_url

SOCKET_NAME = "store.sock"


class EmbeddedStoreProcess(StoreChild):
    """``python -m service.rdf.store_server`` listening on ``<private dir>/store.sock``.

    The directory is made with mode 0700 (``tempfile.mkdtemp``) and is kept across restarts,
    so the service and its workers keep the address they were given; `stop` removes it. A
    short path under the temporary directory, because a socket path is limited to 107 bytes.

    Parameters
    ----------
    location
        Directory of the database (created if missing); ``None`` for an in-memory store.
    timeout_seconds
        The server stops streaming an answer past this (it cannot interrupt a sort that has
        not produced its first row: the service recycles the store for those).
    union_default_graph
        A query without ``GRAPH`` sees the triples of all graphs.
    datasets
        Further datasets the server holds, each its own store (`dataset_url`).
    **options
        ``startup_timeout_seconds``, ``log_path``, ``die_with_parent``: see `StoreChild`.

    Examples
    --------
    >>> with EmbeddedStoreProcess("data/oxigraph") as embedded:  # doctest: +SKIP
    ...     store = TripleStore.for_oxigraph(embedded.url)  # unix:/tmp/heritage-store-…/store.sock
    """

    name = "embedded store"

    def __init__(
        self,
        location: str | os.PathLike[str] | None,
        *,
        datasets: tuple[str, ...] = (),
        **options: Any,
    ) -> None:
        super().__init__(location, **options)
        self.datasets = datasets
        self.socket_dir: Path | None = None

    @property
    def socket_path(self) -> Path:
        if self.socket_dir is None:
            raise RuntimeError("the embedded store is not started")
        return self.socket_dir / SOCKET_NAME

    @property
    def url(self) -> str:
        """``unix:/tmp/heritage-store-…/store.sock``."""
        return socket_url(str(self.socket_path))

    def dataset_url(self, name: str) -> str:
        """The address of one of ``datasets``: ``unix:/…/store.sock/datasets/NAME``."""
        if name not in self.datasets:
            raise KeyError(f"the store holds no dataset {name!r}")
        return f"{self.url}{DATASETS_PATH}/{name}"

    def command(self) -> list[str]:
        command = [sys.executable, "-m", "service.rdf.store_server"]
        command += ["--socket", str(self.socket_path)]
        for name in self.datasets:
            command += ["--dataset", name]
        if self.location is not None:
            command += ["--location", str(self.location)]
        if self.timeout_seconds is not None:
            command += ["--timeout-s", str(self.timeout_seconds)]
        if self.union_default_graph:
            command.append("--union-default-graph")
        return command

    def _before_spawn(self) -> None:
        if self.socket_dir is None:
            self.socket_dir = Path(tempfile.mkdtemp(prefix="heritage-store-"))

    def _probe(self) -> bool:
        if not self.socket_path.exists():
            return False
        transport = httpx.HTTPTransport(uds=str(self.socket_path))
        with httpx.Client(transport=transport) as client:
            return self._answers(client, f"{SOCKET_BASE_URL}/query")

    def _environment(self) -> dict[str, str]:
        # One malloc arena: the evaluating threads' own arenas kept what a 1 MB VALUES query
        # had freed (RSS 50 -> 73 MB after it, malloc_trim or not; 51 MB with one arena, and
        # no slower on a broad query: 150-157 ms either way).
        return {"MALLOC_ARENA_MAX": "1", **os.environ}

    def _after_stop(self) -> None:
        if self.socket_dir is not None:
            shutil.rmtree(self.socket_dir, ignore_errors=True)
            self.socket_dir = None
