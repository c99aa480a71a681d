"""``oxigraph serve`` as a child process: the embedded triple store of ``heritage serve``, and
the real store of the tests."""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import IO, Self

import httpx

log = logging.getLogger(__name__)

BINARY_NAME = "oxigraph"
PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
LISTENING = "Listening for requests at"  # what oxigraph serve prints once bound


class OxigraphStartError(RuntimeError):
    """``oxigraph serve`` did not start; the message ends with what it printed."""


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


def _die_with_parent_hook() -> Callable[[], None] | None:
    """A ``preexec_fn`` asking Linux to SIGTERM the child when its parent dies.

    Without it, a parent killed with SIGKILL leaves Oxigraph running and holding the data
    directory's lock, so the next start fails. Linux sends the signal when the *thread* that
    started the child ends, so start the process from a long-lived thread (the main one).
    """
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up before fork, only called after
    parent = os.getpid()

    def hook() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        if os.getppid() != parent:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)

    return hook


class OxigraphProcess:
    """``oxigraph serve --location DIR --bind HOST:PORT`` in its own session.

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
    startup_timeout_seconds
        How long `start` waits for the server to answer.
    log_path
        File that collects the server's output (appended); default: a temporary file,
        removed by `stop`.
    die_with_parent
        On Linux, have the server terminated when this process dies, even by SIGKILL.

    Examples
    --------
    >>> with OxigraphProcess("data/oxigraph", timeout_seconds=10) as oxigraph:  # doctest: +SKIP
    ...     store = TripleStore.for_oxigraph(oxigraph.url)
    """

    def __init__(
        self,
        location: str | os.PathLike[str] | None,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        timeout_seconds: float | None = None,
        union_default_graph: bool = False,
        binary: str | os.PathLike[str] | None = None,
        startup_timeout_seconds: float = 30.0,
        log_path: str | os.PathLike[str] | None = None,
        die_with_parent: bool = True,
    ) -> None:
        self.location = Path(location) if location is not None else None
        self.host = host
        self.requested_port = port
        self.port = port
        self.timeout_seconds = timeout_seconds
        self.union_default_graph = union_default_graph
        self.binary = str(binary) if binary is not None else None
        self.startup_timeout_seconds = startup_timeout_seconds
        self.die_with_parent = die_with_parent
        self._own_log = log_path is None
        self.log_path: Path | None = Path(log_path) if log_path is not None else None
        self._log_start = 0
        self._log: IO[bytes] | None = None
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """The server's base URL, e.g. ``http://127.0.0.1:40123``."""
        if self.process is None:
            raise RuntimeError("the Oxigraph process is not started")
        return f"http://{self.host}:{self.port}"

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def command(self) -> list[str]:
        """The command line `start` runs."""
        command = [self.binary or find_oxigraph_binary(), "serve"]
        if self.location is not None:
            command += ["--location", str(self.location)]
        command += ["--bind", f"{self.host}:{self.port}"]
        if self.timeout_seconds is not None:
            command += ["--timeout-s", str(max(1, math.ceil(self.timeout_seconds)))]
        if self.union_default_graph:
            command.append("--union-default-graph")
        return command

    def start(self) -> Self:
        """Start the server and wait until it answers a query.

        Raises
        ------
        OxigraphStartError
            When it exits or stays silent past ``startup_timeout_seconds``.
        """
        if self.process is not None:
            raise RuntimeError("the Oxigraph process is already started")
        if self.location is not None:
            self.location.mkdir(parents=True, exist_ok=True)
        self._open_log()
        # A picked port can be taken by someone else before the server binds it: pick again.
        attempts = 3 if self.requested_port == 0 else 1
        for attempt in range(attempts):
            if self.requested_port == 0:
                self.port = _free_port(self.host)
            assert self.log_path is not None
            self._log_start = self.log_path.stat().st_size  # this attempt's output only
            self._spawn()
            try:
                self._wait_until_ready()
                return self
            except OxigraphStartError:
                address_taken = "Address already in use" in self.log_text()
                self._terminate()
                if not address_taken or attempt == attempts - 1:
                    self._close_log()
                    raise
        raise AssertionError("unreachable")

    def restart(self, grace_seconds: float = 10.0) -> Self:
        """Stop the server if it still runs, then start it again on the same port: the
        service and its workers keep the URL they were given."""
        self._terminate(grace_seconds)
        self.requested_port = self.port
        if self._log is not None:  # the log file stays: it tells what happened before
            self._log.close()
            self._log = None
        return self.start()

    def stop(self, grace_seconds: float = 10.0) -> int | None:
        """SIGTERM, then SIGKILL after ``grace_seconds``; returns the exit status."""
        status = self._terminate(grace_seconds)
        self._close_log()
        return status

    def log_text(self) -> str:
        """What the server printed since `start`."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        with open(self.log_path, "rb") as log:
            log.seek(self._log_start)
            return log.read().decode("utf-8", errors="replace")

    def __enter__(self) -> Self:
        return self if self.process is not None else self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.stop()

    def __repr__(self) -> str:
        state = f"pid {self.process.pid}" if self.process else "not started"
        where = str(self.location) if self.location is not None else "in memory"
        return f"{type(self).__name__}({where!r}, {self.host}:{self.port}, {state})"

    def _open_log(self) -> None:
        if self.log_path is None:
            handle, name = tempfile.mkstemp(prefix="oxigraph-", suffix=".log")
            os.close(handle)
            self.log_path = Path(name)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        # Append mode: the child's writes land at the end whatever we read meanwhile.
        self._log = open(self.log_path, "ab")  # noqa: SIM115  (closed by stop)

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None
        if self._own_log and self.log_path is not None:
            with contextlib.suppress(FileNotFoundError):
                self.log_path.unlink()
            self.log_path = None

    def _spawn(self) -> None:
        hook = _die_with_parent_hook() if self.die_with_parent else None
        self.process = subprocess.Popen(
            self.command(),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # Ctrl-C reaches the parent, which stops us in order
            preexec_fn=hook,
        )

    def _wait_until_ready(self) -> None:
        """Until the server answers a query and says it listens.

        An answer alone could come from another server on the port (one we failed to
        displace); the "Listening" line proves the bind was ours. Should a version word it
        otherwise, a second of answers from a live child will do.
        """
        assert self.process is not None
        deadline = time.monotonic() + self.startup_timeout_seconds
        probe = f"http://{self.host}:{self.port}/query"
        answering_since: float | None = None
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise OxigraphStartError(
                    f"oxigraph exited with status {self.process.returncode}: "
                    f"{' '.join(self.command())}\n{self.log_text()}"
                )
            if self._answers(probe):
                answering_since = answering_since or time.monotonic()
                if LISTENING in self.log_text() or time.monotonic() - answering_since >= 1.0:
                    return
            time.sleep(0.05)
        raise OxigraphStartError(
            f"oxigraph did not answer on {probe} within {self.startup_timeout_seconds} s\n"
            f"{self.log_text()}"
        )

    @staticmethod
    def _answers(probe: str) -> bool:
        try:
            answer = httpx.post(
                probe,
                data={"query": "ASK {}"},
                headers={"Accept": "application/sparql-results+json"},
                timeout=1.0,
            )
        except httpx.TransportError:
            return False
        return answer.status_code == 200

    def _terminate(self, grace_seconds: float = 10.0) -> int | None:
        process = self.process
        if process is None:
            return None
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                process.wait(grace_seconds)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()
        self.process = None
        return process.returncode


class StoreSupervisor:
    """Watches an :class:`OxigraphProcess` from a thread and restarts it when it dies.

    After each restart ``on_restart`` runs (the service replays the graph changes written
    while the store was down). A store that will not start again is retried after 1, 2,
    4 ... seconds, at most ``max_backoff_seconds`` apart.
    """

    def __init__(
        self,
        process: OxigraphProcess,
        *,
        on_restart: Callable[[], object] | None = None,
        check_seconds: float = 1.0,
        max_backoff_seconds: float = 60.0,
    ) -> None:
        self.process = process
        self.on_restart = on_restart
        self.check_seconds = check_seconds
        self.max_backoff_seconds = max_backoff_seconds
        self.restarts = 0
        self._stopped = threading.Event()
        self._wake = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="store-supervisor", daemon=True)

    def start(self) -> Self:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop watching (call before stopping the process, or it is restarted)."""
        self._stopped.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout=30)

    def recycle(self, reason: str) -> None:
        """Kill the server now and let the watcher start it again: the only way to stop a
        query Oxigraph does not cancel itself (a sort, a large VALUES join). RocksDB's
        write-ahead log keeps every acknowledged write; requests in flight fail and are
        retried (the outbox replays writes after the restart)."""
        child = self.process.process
        if child is not None and child.poll() is None:
            log.warning("recycling the triple store: %s", reason)
            child.kill()
        self._wake.set()

    def _watch(self) -> None:
        delay, failures = self.check_seconds, 0
        while True:
            self._wake.wait(delay)
            self._wake.clear()
            if self._stopped.is_set():
                return
            child = self.process.process
            if child is not None and child.poll() is None:
                delay, failures = self.check_seconds, 0
                continue
            status = child.returncode if child is not None else None
            log.error("the triple store exited (status %s); restarting it", status)
            try:
                self.process.restart()
            except (OxigraphStartError, OSError) as exc:
                failures += 1
                delay = min(2.0 ** (failures - 1), self.max_backoff_seconds)
                log.error(
                    "the triple store did not start again (%s); next try in %.0f s", exc, delay
                )
                continue
            self.restarts += 1
            delay, failures = self.check_seconds, 0
            log.warning(
                "the triple store is back at %s (restart %d)", self.process.url, self.restarts
            )
            if self.on_restart is not None:
                try:
                    self.on_restart()
                except Exception:  # the sweeper replays later anyway
                    log.exception("replaying graph changes after the restart failed")
