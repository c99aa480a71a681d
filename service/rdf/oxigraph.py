"""``oxigraph serve`` as a child process on a TCP port: the store of the tests that stand for
docker-compose (where Oxigraph's own image serves on an internal network)."""

from __future__ import annotations

import math
import os
import shutil
import socket
import sys
from pathlib import Path
from typing import Any

import httpx

from service.rdf.child import StoreChild, StoreStartError

BINARY_NAME = "oxigraph"
LISTENING = "Listening for requests at"  # what oxigraph serve prints once bound
OxigraphStartError = StoreStartError  # the name callers knew first


def find_oxigraph_binary() -> str:
    """The ``oxigraph`` executable: next to this Python (the venv's ``bin``) first, then PATH.

    Raises
    ------
    FileNotFoundError
        When there is none (``pip install oxigraph`` provides it).
    """
    beside_python = Path(sys.executable).parent / BINARY_NAME
    if beside_python.is_file() and os.access(beside_python, os.X_OK):
        return str(beside_python)
    on_path = shutil.which(BINARY_NAME)
    if on_path:
        return on_path
    raise FileNotFoundError(
        f"no {BINARY_NAME!r} executable beside {sys.executable} or on PATH; "
        "install it with `pip install oxigraph`"
    )


def _free_port(host: str) -> int:
    with socket.socket() as probe:
        probe.bind((host, 0))
        port: int = probe.getsockname()[1]
        return port


class OxigraphProcess(StoreChild):
    """``oxigraph serve --location DIR --bind HOST:PORT`` in its own session.

    Oxigraph has no authentication: anyone who reaches the port may write. Use it where the
    network is private (tests, a compose network); ``heritage serve`` runs
    `EmbeddedStoreProcess` instead.

    Parameters
    ----------
    location
        Directory of the database (created if missing); ``None`` for an in-memory store.
    host, port
        Where to listen; port 0 picks a free one.
    timeout_seconds
        ``--timeout-s``: Oxigraph cancels a query running longer (rounded up to whole seconds).
        It does not interrupt every kind of evaluation, so clients keep their own timeout too.
    union_default_graph
        ``--union-default-graph``: a query without ``GRAPH`` sees the triples of all graphs.
    binary
        The executable; default: `find_oxigraph_binary`.
    **options
        ``startup_timeout_seconds``, ``log_path``, ``die_with_parent``: see `StoreChild`.

    Examples
    --------
    >>> with OxigraphProcess("data/oxigraph", timeout_seconds=10) as oxigraph:  # doctest: +SKIP
    ...     store = TripleStore.for_oxigraph(oxigraph.url)
    """

    name = "oxigraph"

    def __init__(
        self,
        location: str | os.PathLike[str] | None,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        binary: str | os.PathLike[str] | None = None,
        **options: Any,
    ) -> None:
        super().__init__(location, **options)
        self.host = host
        self.requested_port = port
        self.port = port
        self.binary = str(binary) if binary is not None else None

    @property
    def url(self) -> str:
        """The server's base URL, e.g. ``http://127.0.0.1:40123``."""
        if self.process is None:
            raise RuntimeError("the Oxigraph process is not started")
        return f"http://{self.host}:{self.port}"

    def command(self) -> list[str]:
        command = [self.binary or find_oxigraph_binary(), "serve"]
        if self.location is not None:
            command += ["--location", str(self.location)]
        command += ["--bind", f"{self.host}:{self.port}"]
        if self.timeout_seconds is not None:
            command += ["--timeout-s", str(max(1, math.ceil(self.timeout_seconds)))]
        if self.union_default_graph:
            command.append("--union-default-graph")
        return command

    def _attempts(self) -> int:
        # A picked port can be taken by someone else before the server binds it: pick again.
        return 3 if self.requested_port == 0 else 1

    def _before_spawn(self) -> None:
        if self.requested_port == 0:
            self.port = _free_port(self.host)

    def _retry_after_failure(self) -> bool:
        return "Address already in use" in self.log_text()

    def _keep_address(self) -> None:
        self.requested_port = self.port

    def _probe(self) -> bool:
        with httpx.Client() as client:
            return self._answers(client, f"http://{self.host}:{self.port}/query")

    def _ready(self, answering_for_seconds: float) -> bool:
        """An answer alone could come from another server on the port (one we failed to
        displace); the "Listening" line proves the bind was ours. Should a version word it
        otherwise, a second of answers from a live child will do."""
        return LISTENING in self.log_text() or answering_for_seconds >= 1.0

    def __repr__(self) -> str:
        state = f"pid {self.process.pid}" if self.process else "not started"
        where = str(self.location) if self.location is not None else "in memory"
        return f"{type(self).__name__}({where!r}, {self.host}:{self.port}, {state})"
