"""Ranking the collection against a scan, and enrichment: labelled neighbours vote on a
scan's pattern, motifs and style; its flat boundary area says mould or moulding. Every guess
is an E13 Attribute Assignment for a curator to accept or reject."""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session

from service.assignments.models import AttributeAssignment, ReviewStatus
from service.assignments.schemas import AssignmentIn
from service.assignments.service import AssignmentService
from service.errors import Conflict, NotFound
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan
from service.similarity.models import ScanFeatures
from service.similarity.rerank import Reranked, Reranker
from workers.geometry.retrieval import (
    descriptor_distances,
    labels_by_facet,
    mould_probability,
    vote_labels,
)

DESCRIPTOR_METHODS = ("d2", "saliency-histogram")
#: Candidates the best-view prefilter keeps for SIFT-flow re-ranking.
SIFTFLOW_PREFILTER = 16
KIND_METHOD = "flat-boundary-fraction"
_COLUMNS = {
    "d2": ScanFeatures.d2,
    "saliency-histogram": ScanFeatures.saliency_histogram,
    "siftflow": ScanFeatures.view_vector,
}


class CollectionMatrices:
    """Each method's descriptor matrix of the whole collection, kept between queries while
    ``scan_features`` is unchanged (same row count and latest update).

    Reading 10,000 JSON view vectors back from the database took 2 s a query (measured,
    ``bench/bench_retrieval_scale.py``); checking the stamp takes milliseconds. One cache
    per database URL, shared by the API's threads."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: dict[tuple[str, str], tuple[Any, list[str], np.ndarray, list[str]]] = {}

    def matrix(self, session: Session, method: str) -> tuple[list[str], np.ndarray, list[str]]:
        """(scan ids, (n, b) descriptors, best-view hashes) for ``method``."""
        stamp = tuple(
            session.execute(
                select(func.count(), func.max(ScanFeatures.updated_at)).select_from(ScanFeatures)
            ).one()
        )
        key = (str(session.get_bind().engine.url), method)
        with self._lock:
            entry = self._entries.get(key)
        if entry is not None and entry[0] == stamp:
            return entry[1], entry[2], entry[3]
        column = _COLUMNS[method]
        rows = session.execute(
            select(ScanFeatures.scan_id, column, ScanFeatures.best_view_sha256).order_by(
                ScanFeatures.scan_id
            )
        ).all()
        scan_ids = [row[0] for row in rows]
        width = len(rows[0][1]) if rows else 0
        matrix = np.array([row[1] for row in rows], dtype=np.float64).reshape(len(rows), width)
        views = [row[2] for row in rows]
        with self._lock:
            self._entries[key] = (stamp, scan_ids, matrix, views)
        return scan_ids, matrix, views


COLLECTIONS = CollectionMatrices()


class Match(NamedTuple):
    scan_id: str
    distance: float
    object_ids: list[str]


class QueryFeatures(NamedTuple):
    """What ranking needs of a query: a stored scan's features or a search's."""

    d2: list[float]
    saliency_histogram: list[float]
    view_vector: list[float]
    best_view_sha256: str
    flat_boundary_fraction: float


class Ranking(NamedTuple):
    matches: list[Match]
    reranked: Reranked | None  # how SIFT flow re-ranked, for method=siftflow


class SimilarityService:
    def __init__(self, session: Session, base_iri: str) -> None:
        self.session = session
        self.base = base_iri

    # --- features ------------------------------------------------------------------------

    def store_features(
        self,
        scan_id: str,
        job_id: str,
        *,
        d2: Sequence[float],
        saliency_histogram: Sequence[float],
        flat_boundary_fraction: float,
        view_vector: Sequence[float],
        best_view_sha256: str,
    ) -> None:
        row = self.session.get(ScanFeatures, scan_id)
        if row is None:
            row = ScanFeatures(scan_id=scan_id)
            self.session.add(row)
        row.job_id, row.d2 = job_id, list(d2)
        row.saliency_histogram = list(saliency_histogram)
        row.flat_boundary_fraction = float(flat_boundary_fraction)
        row.view_vector = list(view_vector)
        row.best_view_sha256 = best_view_sha256
        self.session.flush()

    def features(self, scan_id: str) -> ScanFeatures:
        if self.session.get(Scan, scan_id) is None:
            raise NotFound(f"no scan {scan_id}")
        row = self.session.get(ScanFeatures, scan_id)
        if row is None:
            raise Conflict(
                f"scan {scan_id} has not been analysed yet; see GET /scans/{scan_id}/analysis"
            )
        return row

    # --- ranking -------------------------------------------------------------------------

    def similar(
        self, scan_id: str, *, k: int, method: str, reranker: Reranker | None = None,
        prefilter: int = SIFTFLOW_PREFILTER,
    ) -> Ranking:  # fmt: skip
        """The k analysed scans nearest to ``scan_id`` by ``method`` (nearest first)."""
        row = self.features(scan_id)
        query = QueryFeatures(
            list(row.d2), list(row.saliency_histogram), list(row.view_vector),
            row.best_view_sha256, row.flat_boundary_fraction,
        )  # fmt: skip
        return self.rank(
            query, k=k, method=method, reranker=reranker, prefilter=prefilter, exclude=scan_id
        )

    def rank(
        self, query: QueryFeatures, *, k: int, method: str, reranker: Reranker | None = None,
        prefilter: int = SIFTFLOW_PREFILTER, exclude: str | None = None,
    ) -> Ranking:  # fmt: skip
        """The k analysed scans nearest to a query's features by ``method``.

        ``siftflow``: a prefilter (L2 between 16 x 16 best-view vectors, numpy brute force)
        keeps the ``prefilter`` nearest (at least k), which ``reranker`` aligns."""
        if method not in (*DESCRIPTOR_METHODS, "siftflow"):
            raise ValueError(f"unknown method {method!r}")
        scan_ids, collection, views = COLLECTIONS.matrix(self.session, method)
        if exclude is not None and exclude in scan_ids:
            keep_rows = np.array([sid != exclude for sid in scan_ids])
            collection = collection[keep_rows]
            scan_ids = [sid for sid, keep in zip(scan_ids, keep_rows, strict=True) if keep]
            views = [v for v, keep in zip(views, keep_rows, strict=True) if keep]
        if not scan_ids:
            return Ranking([], None)
        reranked = None
        if method == "siftflow":
            if reranker is None:
                raise ValueError("SIFT flow needs a reranker")
            coarse = np.linalg.norm(collection - np.asarray(query.view_vector), axis=1)
            keep = np.argsort(coarse, kind="stable")[: max(prefilter, k)]
            reranked = reranker(query.best_view_sha256, [views[i] for i in keep])
            distances = np.full(len(scan_ids), np.inf)
            distances[keep] = reranked.distances
        else:
            column = _COLUMNS[method].key
            distances = descriptor_distances(np.asarray(getattr(query, column)), collection, method)
        order = np.argsort(distances, kind="stable")[:k]
        objects = self._objects_of([scan_ids[i] for i in order])
        matches = [
            Match(scan_ids[i], float(distances[i]), objects.get(scan_ids[i], [])) for i in order
        ]
        return Ranking(matches, reranked)

    @staticmethod
    def _distances(query: Sequence[float], rows: Sequence[ScanFeatures], method: str) -> np.ndarray:
        column = _COLUMNS[method].key
        collection = np.array([getattr(r, column) for r in rows], dtype=np.float64)
        return descriptor_distances(np.asarray(query), collection, method)

    def _objects_of(self, scan_ids: Sequence[str]) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        links = self.session.execute(
            select(ObjectScan.scan_id, ObjectScan.object_id).where(ObjectScan.scan_id.in_(scan_ids))
        )
        for scan, obj in links:
            out.setdefault(scan, []).append(obj)
        return out

    # --- enrichment ----------------------------------------------------------------------

    def enrich(
        self, scan_id: str, *, k: int = 5, threshold: float = 0.5, method: str = "d2"
    ) -> list[int]:
        """Write the guesses about a scan (or its object) that pass ``threshold``; returns the
        graph outbox entries to push once committed. Terms the record already has, or that
        were suggested before (pending, accepted or rejected), are not suggested again."""
        query = self.features(scan_id)
        own_objects = set(self._objects_of([scan_id]).get(scan_id, []))
        target_object = next(iter(own_objects)) if len(own_objects) == 1 else None
        record = {}
        if target_object is not None:
            obj = self.session.get(HeritageObject, target_object)
            record = dict(obj.record) if obj is not None else {}
        guesses: list[AssignmentIn] = []

        labelled = self._labelled_neighbours(scan_id, own_objects)
        if labelled:
            rows = [row for row, _ in labelled]
            distances = self._distances(getattr(query, _COLUMNS[method].key), rows, method)
            for facet in ("patterns", "motifs", "style"):
                labels = [labels_by_facet(rec)[facet] for _, rec in labelled]
                for vote in vote_labels(labels, distances, k=k):
                    if vote.confidence < threshold:
                        continue
                    guesses.append(
                        self._guess(
                            facet,
                            vote.term,
                            vote.confidence,
                            f"{method}-knn",
                            [rows[i].scan_id for i in vote.voters],
                            scan_id,
                            target_object,
                        )  # fmt: skip
                    )
        probability = mould_probability(query.flat_boundary_fraction)
        kind = "mould" if probability >= 0.5 else "moulding"
        confidence = max(probability, 1 - probability)
        recorded_kind = record.get("kind")
        agrees = recorded_kind == kind or (kind == "moulding" and recorded_kind == "buck")
        if confidence >= threshold and not agrees:
            guesses.append(
                self._guess("kind", kind, confidence, KIND_METHOD, [], scan_id, target_object)
            )

        assignments = AssignmentService(self.session, self.base)
        outbox_ids: list[int] = []
        for guess in guesses:
            if not self._already(record, guess, scan_id):
                outbox_ids += assignments.record(guess).outbox_ids
        return outbox_ids

    def refresh(self, object_id: str, *, k: int, threshold: float) -> list[int]:
        """Enrich every analysed scan of the object again."""
        if self.session.get(HeritageObject, object_id) is None:
            raise NotFound(f"no object {object_id}")
        scans = self.session.scalars(
            select(ObjectScan.scan_id)
            .join(ScanFeatures, ScanFeatures.scan_id == ObjectScan.scan_id)
            .where(ObjectScan.object_id == object_id)
        ).all()
        if not scans:
            raise Conflict(f"no scan of object {object_id} has been analysed yet")
        outbox_ids: list[int] = []
        for scan_id in scans:
            outbox_ids += self.enrich(scan_id, k=k, threshold=threshold)
        return outbox_ids

    @staticmethod
    def _guess(
        facet: str, term: str, confidence: float, method: str, neighbours: list[str],
        scan_id: str, object_id: str | None,
    ) -> AssignmentIn:  # fmt: skip
        target = {"object_id": object_id} if object_id else {"scan_id": scan_id}
        return AssignmentIn(
            **target,
            facet=facet,  # type: ignore[arg-type]
            term=term,
            confidence=round(float(confidence), 4),
            method=method,
            neighbours=neighbours,
        )

    def _already(self, record: dict[str, object], guess: AssignmentIn, scan_id: str) -> bool:
        """Curated already, or guessed before about the object or this scan (a guess made
        while the scan had no record counts too)."""
        curated = record.get(guess.facet)
        if curated == guess.term or (isinstance(curated, list) and guess.term in curated):
            return True
        about = AttributeAssignment.scan_id == scan_id
        if guess.object_id:
            about = about | (AttributeAssignment.object_id == guess.object_id)
        query = select(AttributeAssignment.id).where(
            AttributeAssignment.facet == guess.facet, AttributeAssignment.term == guess.term, about
        )
        return self.session.scalar(query.limit(1)) is not None

    def _labelled_neighbours(
        self, scan_id: str, own_objects: set[str]
    ) -> list[tuple[ScanFeatures, dict[str, object]]]:
        """Analysed scans of other objects whose records carry curated patterns or style."""
        rows = self.session.execute(
            select(ScanFeatures, HeritageObject)
            .join(ObjectScan, ObjectScan.scan_id == ScanFeatures.scan_id)
            .join(HeritageObject, HeritageObject.id == ObjectScan.object_id)
            .where(ScanFeatures.scan_id != scan_id)
        ).all()
        out = []
        for features, obj in rows:
            if obj.id in own_objects:
                continue
            record = dict(obj.record)
            if record.get("patterns") or record.get("style"):
                out.append((features, record))
        return out

    def suggestions(self, object_id: str) -> list[AttributeAssignment]:
        """Pending guesses about the object or about any of its scans."""
        if self.session.get(HeritageObject, object_id) is None:
            raise NotFound(f"no object {object_id}")
        scans = list(
            self.session.scalars(
                select(ObjectScan.scan_id).where(ObjectScan.object_id == object_id)
            )
        )
        query = select(AttributeAssignment).where(
            AttributeAssignment.status == ReviewStatus.pending,
            (AttributeAssignment.object_id == object_id)
            | (AttributeAssignment.scan_id.in_(scans) if scans else False),
        )
        return list(
            self.session.scalars(
                query.order_by(AttributeAssignment.confidence.desc(), AttributeAssignment.id)
            )
        )
