"""Restart the store server when it dies; recycle it when a query runs away."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Self

from service.rdf.child import StoreChild, StoreStartError

log = logging.getLogger(__name__)


class StoreSupervisor:
    """Watches a store server (`EmbeddedStoreProcess`, `OxigraphProcess`) from a thread and
    restarts it when it dies.

    After each restart ``on_restart`` runs (the service replays the graph changes written
    while the store was down). A store that will not start again is retried after 1, 2,
    4 ... seconds, at most ``max_backoff_seconds`` apart.
    """

    def __init__(
        self,
        process: StoreChild,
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
        query the store does not cancel itself (a sort, a large VALUES join). RocksDB's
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
            except (StoreStartError, OSError) as exc:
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
