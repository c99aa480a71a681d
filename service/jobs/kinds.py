"""The kinds of background work: each names its Celery task and the queue it runs on.

Queues split work by its weight so heavy analysis can be routed to its own machines.
"""

from __future__ import annotations

from typing import NamedTuple


class JobKind(NamedTuple):
    name: str
    task: str  # stable dotted Celery task name
    queue: str
    #: a job someone asks for (a search, a cut, an order) is theirs: only their key and the
    #: curators see it; the service's own work on a scan is seen by whoever sees the scan
    owned_by_requester: bool = False


INGEST = JobKind("ingest", "heritage.ingest", "ingest")
ANALYSIS = JobKind("analysis", "heritage.analyse", "analysis")
SEARCH = JobKind("search", "heritage.search", "analysis", owned_by_requester=True)
SEGMENTATION = JobKind("segmentation", "heritage.segment", "analysis", owned_by_requester=True)
ENHANCEMENT = JobKind("enhancement", "heritage.enhance", "analysis", owned_by_requester=True)
FABRICATION = JobKind("fabrication", "heritage.fabricate", "fabrication", owned_by_requester=True)

JOB_KINDS: dict[str, JobKind] = {
    k.name: k for k in (INGEST, ANALYSIS, SEARCH, SEGMENTATION, ENHANCEMENT, FABRICATION)
}
#: ``similarity`` carries short fanned-out SIFT-flow alignments (not jobs: no job row).
QUEUES: tuple[str, ...] = ("ingest", "analysis", "fabrication", "similarity")
SIMILARITY_QUEUE = "similarity"
#: How `heritage serve` runs the queues apart in embedded mode: a worker process per group,
#: so an upload's ingest never waits behind an analysis, a search or an order (sized for 2
#: cores: one process each; `HERITAGE_EMBEDDED_<GROUP>_CONCURRENCY`). docker-compose routes
#: the same way.
EMBEDDED_WORKER_GROUPS: dict[str, tuple[str, ...]] = {
    "ingest": ("ingest",),
    "work": ("analysis", "fabrication", "similarity"),
}
SIFTFLOW_DISTANCES_TASK = "heritage.siftflow_distances"


def register_kind(kind: JobKind) -> None:
    """Add a kind (later capabilities, or test-only kinds in the test suite)."""
    JOB_KINDS[kind.name] = kind
