"""Who may start costly rankings, and how many at once: re-ranking methods (SIFT flow) align
up to a prefilter's worth of best views a query, seconds of CPU, so they take a key and each
key (or, where anonymous use is allowed, each address) gets a bounded number in flight."""

from __future__ import annotations

import threading
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

from service.errors import TooManyRequests

__all__ = ["CostlyQueries", "COSTLY_QUERIES"]


class CostlyQueries:
    """Counts the costly queries each client has running, in one API process."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._running: Counter[str] = Counter()

    @contextmanager
    def admit(self, client: str, limit: int) -> Iterator[None]:
        """Hold one of ``client``'s ``limit`` slots for the block; 429 when none is free."""
        with self._lock:
            if self._running[client] >= limit:
                raise TooManyRequests(
                    f"this client already has {self._running[client]} re-ranking "
                    f"quer{'y' if self._running[client] == 1 else 'ies'} running (at most "
                    f"{limit} at once); retry when it has finished, or use a method that does "
                    "not re-rank (the default, appearance, needs no slot)",
                    limit=limit,
                )
            self._running[client] += 1
        try:
            yield
        finally:
            with self._lock:
                self._running[client] -= 1
                if self._running[client] <= 0:
                    del self._running[client]

    def running(self, client: str) -> int:
        with self._lock:
            return self._running[client]


COSTLY_QUERIES = CostlyQueries()
