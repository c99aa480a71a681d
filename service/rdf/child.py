"""A triple-store server as a child process: started, probed until it answers, stopped in
order, killed with its parent. `OxigraphProcess` (``oxigraph serve`` on TCP) and
`EmbeddedStoreProcess` (the service's own store on a Unix socket) differ only in the command
and the address."""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import signal
import subprocess
import sys
import tempfile
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import IO, Self

import httpx

log = logging.getLogger(__name__)

PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
PROBE_QUERY = {"query": "ASK {}"}


class StoreStartError(RuntimeError):
    """The store server did not start; the message ends with what it printed."""


def die_with_parent_hook() -> Callable[[], None] | None:
    """A ``preexec_fn`` asking Linux to SIGTERM the child when its parent dies.

    Without it, a parent killed with SIGKILL leaves the store running and holding the data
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


class StoreChild(ABC):
    """The life cycle both store servers share.

    Parameters
    ----------
    location
        Directory of the database (created if missing); ``None`` for an in-memory store.
    timeout_seconds
        The server's own query timeout, where it has one (see the subclass).
    union_default_graph
        A query without ``GRAPH`` sees the triples of all graphs.
    startup_timeout_seconds
        How long `start` waits for the server to answer.
    log_path
        File that collects the server's output (appended); default: a temporary file,
        removed by `stop`.
    die_with_parent
        On Linux, have the server terminated when this process dies, even by SIGKILL.
    """

    name = "store"

    def __init__(
        self,
        location: str | os.PathLike[str] | None,
        *,
        timeout_seconds: float | None = None,
        union_default_graph: bool = False,
        startup_timeout_seconds: float = 30.0,
        log_path: str | os.PathLike[str] | None = None,
        die_with_parent: bool = True,
    ) -> None:
        self.location = Path(location) if location is not None else None
        self.timeout_seconds = timeout_seconds
        self.union_default_graph = union_default_graph
        self.startup_timeout_seconds = startup_timeout_seconds
        self.die_with_parent = die_with_parent
        self._own_log = log_path is None
        self.log_path: Path | None = Path(log_path) if log_path is not None else None
        self._log_start = 0
        self._log: IO[bytes] | None = None
        self.process: subprocess.Popen[bytes] | None = None

    # -- what a subclass says ---------------------------------------------------------------

    @property
    @abstractmethod
    def url(self) -> str:
        """The address clients use (`TripleStore.for_oxigraph` takes it)."""

    @abstractmethod
    def command(self) -> list[str]:
        """The command line `start` runs."""

    @abstractmethod
    def _probe(self) -> bool:
        """Whether the server answers ``ASK {}`` now."""

    def _attempts(self) -> int:
        """How many times `start` may try (a picked TCP port can be taken meanwhile)."""
        return 1

    def _before_spawn(self) -> None:  # noqa: B027  (a hook: most subclasses need none)
        """Choose the address of this attempt."""

    def _ready(self, answering_for_seconds: float) -> bool:
        """Whether an answering server is surely ours (see `OxigraphProcess`)."""
        return True

    def _retry_after_failure(self) -> bool:
        return False

    def _after_stop(self) -> None:  # noqa: B027  (a hook: most subclasses need none)
        """Release what `_before_spawn` took (called once, by `stop`)."""

    def _environment(self) -> dict[str, str] | None:
        """The child's environment; ``None``: this process's."""
        return None

    # -- life cycle -------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def start(self) -> Self:
        """Start the server and wait until it answers a query.

        Raises
        ------
        StoreStartError
            When it exits or stays silent past ``startup_timeout_seconds``.
        """
        if self.process is not None:
            raise RuntimeError(f"the {self.name} process is already started")
        if self.location is not None:
            self.location.mkdir(parents=True, exist_ok=True)
        self._open_log()
        attempts = self._attempts()
        for attempt in range(attempts):
            self._before_spawn()
            assert self.log_path is not None
            self._log_start = self.log_path.stat().st_size  # this attempt's output only
            self._spawn()
            try:
                self._wait_until_ready()
                return self
            except StoreStartError:
                retry = self._retry_after_failure()
                self._terminate()
                if not retry or attempt == attempts - 1:
                    self._close_log()
                    self._after_stop()
                    raise
        raise AssertionError("unreachable")

    def restart(self, grace_seconds: float = 10.0) -> Self:
        """Stop the server if it still runs, then start it again at the same address: the
        service and its workers keep the URL they were given."""
        self._terminate(grace_seconds)
        self._keep_address()
        if self._log is not None:  # the log file stays: it tells what happened before
            self._log.close()
            self._log = None
        return self.start()

    def _keep_address(self) -> None:  # noqa: B027  (a hook: most subclasses need none)
        """Make the next `start` reuse this address."""

    def stop(self, grace_seconds: float = 10.0) -> int | None:
        """SIGTERM, then SIGKILL after ``grace_seconds``; returns the exit status."""
        status = self._terminate(grace_seconds)
        self._close_log()
        self._after_stop()
        return status

    def log_text(self) -> str:
        """What the server printed since `start`."""
        if self.log_path is None or not self.log_path.exists():
            return ""
        with open(self.log_path, "rb") as log_file:
            log_file.seek(self._log_start)
            return log_file.read().decode("utf-8", errors="replace")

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
        address = self.url if self.process else "-"
        return f"{type(self).__name__}({where!r}, {address}, {state})"

    def _open_log(self) -> None:
        if self.log_path is None:
            handle, name = tempfile.mkstemp(prefix=f"{self.name}-", suffix=".log")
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
        hook = die_with_parent_hook() if self.die_with_parent else None
        self.process = subprocess.Popen(
            self.command(),
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # Ctrl-C reaches the parent, which stops us in order
            preexec_fn=hook,
            env=self._environment(),
        )

    def _wait_until_ready(self) -> None:
        assert self.process is not None
        deadline = time.monotonic() + self.startup_timeout_seconds
        answering_since: float | None = None
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise StoreStartError(
                    f"{self.name} exited with status {self.process.returncode}: "
                    f"{' '.join(self.command())}\n{self.log_text()}"
                )
            if self._probe():
                answering_since = answering_since or time.monotonic()
                if self._ready(time.monotonic() - answering_since):
                    return
            time.sleep(0.05)
        raise StoreStartError(
            f"{self.name} did not answer at {self.url} within {self.startup_timeout_seconds} s\n"
            f"{self.log_text()}"
        )

    @staticmethod
    def _answers(client: httpx.Client, url: str) -> bool:
        try:
            answer = client.post(
                url,
                data=PROBE_QUERY,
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
        terminate(process, grace_seconds)
        self.process = None
        return process.returncode


def terminate(process: subprocess.Popen[bytes], grace_seconds: float) -> None:
    """SIGTERM, then SIGKILL if it has not exited after ``grace_seconds``."""
    if process.poll() is not None:
        return
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(grace_seconds)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
