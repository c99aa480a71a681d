"""Crashes on purpose, for the fault suite (`tests/reliability/`): with ``HERITAGE_FAILPOINTS``
set, the process running a job SIGKILLs itself at a named point of one attempt, as a power cut
or the kernel's OOM killer would, so every stage of every kind of job can be crashed.

``HERITAGE_FAILPOINTS="ingest:claimed@1,analysis:progress2@2"``: ``kind:point@attempt``. Points:
``claimed`` (the claim committed, nothing done yet), ``progress<N>`` (at the N-th progress
report), ``saved`` (the work done and its files written, nothing committed), ``committed`` (the
outcome committed, the broker's message not yet acknowledged). Unset, as in production, a point
costs a lookup in an empty set.
"""

from __future__ import annotations

import logging
import os
import signal
from functools import lru_cache

log = logging.getLogger(__name__)

VARIABLE = "HERITAGE_FAILPOINTS"


@lru_cache(maxsize=1)
def _armed(spec: str) -> frozenset[tuple[str, str, int]]:
    points = set()
    for item in filter(None, (part.strip() for part in spec.split(","))):
        where, _, attempt = item.rpartition("@")
        kind, _, point = where.partition(":")
        if not (kind and point and attempt.isdigit()):
            raise ValueError(f"{VARIABLE}: {item!r} is not kind:point@attempt")
        points.add((kind, point, int(attempt)))
    return frozenset(points)


def failpoint(kind: str, point: str, attempt: int) -> None:
    """SIGKILL this process if the point is armed for this kind and attempt."""
    if (kind, point, attempt) in _armed(os.environ.get(VARIABLE, "")):
        log.warning("failpoint %s:%s@%d: killing this process", kind, point, attempt)
        os.kill(os.getpid(), signal.SIGKILL)
