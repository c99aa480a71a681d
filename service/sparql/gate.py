"""How many SPARQL queries anonymous clients may run at once.

A SPARQL query can cost the store seconds of CPU, and the machine has few cores: without a
cap, a handful of anonymous requests pins every one of them. Anonymous queries are capped per
client address and in all; a caller with an API key is not (the keys are the museum's own
staff and partners, and each key can be revoked).
"""

from __future__ import annotations

import threading
from collections import Counter
from dataclasses import dataclass, field

from service.errors import AppError

#: Defaults for a 2-core machine: two queries per anonymous client, four anonymous in all
#: (settings ``sparql_anonymous_per_client`` and ``sparql_anonymous_total``).
DEFAULT_PER_CLIENT = 2
DEFAULT_TOTAL = 4
RETRY_AFTER_SECONDS = 2


class TooManyQueries(AppError):
    status, type_slug, title = 429, "too-many-queries", "Too many queries at once"


@dataclass
class QueryGate:
    """Counts running anonymous queries; `enter` admits one or raises `TooManyQueries`."""

    per_client: int = DEFAULT_PER_CLIENT
    total: int = DEFAULT_TOTAL
    _running: Counter[str] = field(default_factory=Counter)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def enter(self, client: str | None) -> Slot:
        """A slot for a query from ``client`` (an address); ``None``: a caller with a key,
        always admitted."""
        if client is None:
            return Slot(self, None)
        with self._lock:
            if self._running[client] >= self.per_client:
                raise self._refused(
                    f"at most {self.per_client} queries at once from one address without an "
                    "API key; wait for one to finish"
                )
            if sum(self._running.values()) >= self.total:
                raise self._refused(
                    f"at most {self.total} queries at once from clients without an API key; "
                    "retry shortly"
                )
            self._running[client] += 1
        return Slot(self, client)

    def running(self, client: str | None = None) -> int:
        with self._lock:
            return sum(self._running.values()) if client is None else self._running[client]

    def _leave(self, client: str) -> None:
        with self._lock:
            self._running[client] -= 1
            if self._running[client] <= 0:
                del self._running[client]

    @staticmethod
    def _refused(detail: str) -> TooManyQueries:
        error = TooManyQueries(detail)
        error.headers["Retry-After"] = str(RETRY_AFTER_SECONDS)
        return error


class Slot:
    """One admitted query; `release` is idempotent, so every path out may call it."""

    def __init__(self, gate: QueryGate, client: str | None) -> None:
        self._gate, self._client = gate, client
        self._released = client is None

    def release(self) -> None:
        if not self._released:
            self._released = True
            assert self._client is not None
            self._gate._leave(self._client)
