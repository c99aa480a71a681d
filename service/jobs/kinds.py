"""The kinds of background work: each names its Celery task and the queue it runs on.

Queues split work by its weight so heavy analysis can be routed to its own machines.
"""

from __future__ import annotations

from typing import NamedTuple


class JobKind(NamedTuple):
    name: str
    task: str  # stable dotted Celery task name
    queue: str


INGEST = JobKind("ingest", "heritage.ingest", "ingest")
ANALYSIS = JobKind("analysis", "heritage.analyse", "analysis")
SEARCH = JobKind("search", "heritage.search", "analysis")
SEGMENTATION = JobKind("segmentation", "heritage.segment", "analysis")
ENHANCEMENT = JobKind("enhancement", "heritage.enhance", "analysis")
FABRICATION = JobKind("fabrication", "heritage.fabricate", "fabrication")

JOB_KINDS: dict[str, JobKind] = {
    k.name: k for k in (INGEST, ANALYSIS, SEARCH, SEGMENTATION, ENHANCEMENT, FABRICATION)
}
#: ``similarity`` carries short fanned-out SIFT-flow alignments (not jobs: no job row).
QUEUES: tuple[str, ...] = ("ingest", "analysis", "fabrication", "similarity")
SIMILARITY_QUEUE = "similarity"
SIFTFLOW_DISTANCES_TASK = "heritage.siftflow_distances"


def register_kind(kind: JobKind) -> None:
    """Add a kind (later capabilities, or test-only kinds in the test suite)."""
    JOB_KINDS[kind.name] = kind
