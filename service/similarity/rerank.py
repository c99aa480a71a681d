"""Who aligns the prefilter's candidates with SIFT flow: the API process itself, or the
workers on the ``similarity`` queue as one Celery group (chunks of a few alignments each),
so that adding workers, on this machine or others, shortens a query."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from service.blobs import BlobStore
from service.errors import NotFound
from service.jobs.kinds import SIFTFLOW_DISTANCES_TASK, SIMILARITY_QUEUE
from workers.geometry.pictures import read_grayscale
from workers.geometry.retrieval import siftflow_rerank

if TYPE_CHECKING:
    from celery import Celery

log = logging.getLogger(__name__)


class Reranked(NamedTuple):
    distances: np.ndarray  # (k,) one per candidate, in their order
    where: str  # "api" or "workers"
    tasks: int  # Celery tasks the alignments were split into (0 in the API)
    seconds: float


class Reranker(Protocol):
    def __call__(self, query_view: str, candidate_views: Sequence[str]) -> Reranked: ...


def _read(blobs: BlobStore, sha256: str) -> np.ndarray:
    path = blobs.path(sha256)
    if not path.is_file():
        raise NotFound(f"a best view ({sha256[:12]}...) is missing from the blob store")
    return read_grayscale(path)


class LocalReranker:
    """SIFT flow in this process, one candidate after another."""

    def __init__(self, blobs: BlobStore) -> None:
        self.blobs = blobs

    def __call__(self, query_view: str, candidate_views: Sequence[str]) -> Reranked:
        start = time.perf_counter()
        views = [_read(self.blobs, sha) for sha in candidate_views]
        distances = siftflow_rerank(_read(self.blobs, query_view), views)
        return Reranked(distances, "api", 0, time.perf_counter() - start)


class CeleryReranker:
    """A group of ``heritage.siftflow_distances`` tasks of ``chunk`` candidates each.

    If the workers do not answer within ``timeout`` seconds (none running, all busy with
    long analyses), the group is revoked and the API aligns the candidates itself: the
    query is slower, never lost."""

    def __init__(
        self,
        celery: Celery,
        blobs: BlobStore,
        *,
        chunk: int,
        timeout: float,
        queue: str = SIMILARITY_QUEUE,
    ) -> None:
        self.celery, self.blobs = celery, blobs
        self.chunk, self.timeout, self.queue = chunk, timeout, queue

    def __call__(self, query_view: str, candidate_views: Sequence[str]) -> Reranked:
        from celery import group

        start = time.perf_counter()
        chunks = [
            list(candidate_views[i : i + self.chunk])
            for i in range(0, len(candidate_views), self.chunk)
        ]
        if not chunks:
            return Reranked(np.zeros(0), "workers", 0, 0.0)
        signature = self.celery.signature
        result = group(
            signature(SIFTFLOW_DISTANCES_TASK, args=(query_view, c), queue=self.queue)
            for c in chunks
        ).apply_async()
        try:
            answers = result.get(timeout=self.timeout, interval=0.02)
        except Exception as exc:  # a timeout, or a worker that failed its chunk
            log.warning("SIFT-flow re-ranking on the workers failed (%s); aligning here", exc)
            try:
                result.revoke()  # frees the workers; not possible over the embedded broker
            except Exception:
                log.debug("could not revoke the re-ranking group", exc_info=True)
            local = LocalReranker(self.blobs)(query_view, candidate_views)
            return local._replace(seconds=time.perf_counter() - start)
        finally:
            try:
                result.forget()
            except Exception:  # an answer never written (timed out) has nothing to forget
                log.debug("could not forget the re-ranking results", exc_info=True)
        distances = np.array([d for answer in answers for d in answer], dtype=np.float64)
        return Reranked(distances, "workers", len(chunks), time.perf_counter() - start)
