"""Ranking the collection against a scan, and enrichment: labelled neighbours vote on a
scan's pattern, motifs and style; its flat boundary area says mould or moulding. Every guess
is an E13 Attribute Assignment for a curator to accept or reject."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, nullcontext
from typing import Any, NamedTuple

import numpy as np
from sqlalchemy.orm import Session

from service.access.gate import hidden_ids
from service.assignments.models import AttributeAssignment
from service.assignments.schemas import (
    MAX_EVIDENCE_NEIGHBOURS,
    MAX_EVIDENCE_TERM,
    MAX_EVIDENCE_VOTES,
    AssignmentIn,
    Evidence,
    NeighbourEvidence,
    VoteShare,
)
from service.assignments.service import AssignmentService
from service.errors import Conflict, NotFound
from service.scans.models import Scan
from service.settings import Settings
from service.similarity.models import ScanFeatures
from service.similarity.repository import FeaturesRepository
from service.similarity.rerank import Reranked, Reranker
from workers.geometry.calibration import calibrate_votes
from workers.geometry.learned_metric import Discriminant, discriminant_distances, fit_discriminant
from workers.geometry.retrieval import Vote, labels_by_facet, mould_probability, vote_labels
from workers.geometry.retrieval_methods import DESCRIPTORS, ENRICHMENT_METHOD, METHODS

KIND_METHOD = "flat-boundary-fraction"
#: The most neighbours one request may ask for (the routes' bound on ``k``).
MAX_K = 100
#: Entered around a ranking's costly work (re-ranking); may refuse it by raising.
Admission = Callable[[], AbstractContextManager[None]]
#: Candidates the prefilter keeps for SIFT-flow re-ranking: the setting's default.
SIFTFLOW_PREFILTER: int = Settings.model_fields["similarity_prefilter"].default


class CollectionMatrices:
    """Each method's descriptor matrix of the whole collection, kept between queries while
    ``scan_features`` is unchanged (same row count and latest update).

    Reading 10,000 JSON view vectors back from the database took 2 s a query (measured,
    ``bench/bench_retrieval_scale.py``); checking the stamp takes milliseconds. One cache
    per database URL, shared by the API's threads."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: dict[tuple[str, str], tuple[Any, list[str], np.ndarray, list[str]]] = {}

    def matrix(
        self, features: FeaturesRepository, method: str, stamp: tuple[Any, ...] | None = None
    ) -> tuple[list[str], np.ndarray, list[str]]:
        """(scan ids, (n, b) descriptors, best-view hashes) for ``method``; ``stamp`` is
        :meth:`FeaturesRepository.stamp` when the caller has just read it."""
        stamp = features.stamp() if stamp is None else stamp
        key = (_database(features), method)
        with self._lock:
            entry = self._entries.get(key)
        if entry is not None and entry[0] == stamp:
            return entry[1], entry[2], entry[3]
        rows = features.vectors(METHODS[method].descriptor)
        scan_ids = [row[0] for row in rows]
        width = len(rows[0][1]) if rows else 0
        matrix = np.array([row[1] for row in rows], dtype=np.float64).reshape(len(rows), width)
        views = [row[2] for row in rows]
        with self._lock:
            self._entries[key] = (stamp, scan_ids, matrix, views)
        return scan_ids, matrix, views


def _database(features: FeaturesRepository) -> str:
    return str(features.session.get_bind().engine.url)


COLLECTIONS = CollectionMatrices()


class LearnedMetrics:
    """The discriminant of a learning method, fitted on the collection's labelled scans and
    kept while neither the features nor the labels change. The query's own scan is left
    out of the fit, so a labelled scan is not ranked with the help of its own label."""

    ENTRIES = 64

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: OrderedDict[tuple[Any, ...], Discriminant | None] = OrderedDict()

    def get(
        self, features: FeaturesRepository, stamp: tuple[Any, ...], labels: tuple[Any, ...],
        scan_ids: list[str], collection: np.ndarray, exclude: str | None,
    ) -> Discriminant | None:  # fmt: skip
        def key(left_out: str | None) -> tuple[Any, ...]:
            return (_database(features), collection.shape[1], stamp, labels, left_out)

        with self._lock:
            if key(exclude) in self._entries:  # the same query again: no database read
                self._entries.move_to_end(key(exclude))
                return self._entries[key(exclude)]
        patterns = features.curated_patterns()
        # only a labelled query changes the fit when left out: the others share one
        left_out = exclude if exclude in patterns else None
        with self._lock:
            found = key(left_out) in self._entries
            fitted = self._entries.get(key(left_out))
        if not found:
            rows, names = [], []
            for i, scan_id in enumerate(scan_ids):
                if scan_id != left_out:
                    for pattern in patterns.get(scan_id, []):
                        rows.append(i)
                        names.append(pattern)
            fitted = fit_discriminant(collection[rows], names) if rows else None
        with self._lock:
            self._entries[key(left_out)] = self._entries[key(exclude)] = fitted
            while len(self._entries) > self.ENTRIES:
                self._entries.popitem(last=False)
        return fitted


LEARNED = LearnedMetrics()


class RankingCache:
    """Whole rankings (scan ids nearest first, their distances, how they were re-ranked) by
    (database, query, method, candidates considered, collection version), least recently
    used first out. A repeated ``/similar?method=siftflow`` costs a lookup instead of up to
    a prefilter's worth of alignments; any change to ``scan_features`` (a scan analysed,
    re-analysed or deleted) changes the version, so a stale ranking is never served."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._entries: OrderedDict[tuple[Any, ...], tuple[list[str], np.ndarray, Any]] = (
            OrderedDict()
        )

    def get(self, key: tuple[Any, ...]) -> tuple[list[str], np.ndarray, Any] | None:
        with self._lock:
            entry = self._entries.get(key)
            if entry is not None:
                self._entries.move_to_end(key)
            return entry

    def put(
        self, key: tuple[Any, ...], entry: tuple[list[str], np.ndarray, Any], capacity: int
    ) -> None:
        with self._lock:
            self._entries[key] = entry
            self._entries.move_to_end(key)
            while len(self._entries) > capacity:
                self._entries.popitem(last=False)


RANKINGS = RankingCache()


class Match(NamedTuple):
    scan_id: str
    distance: float
    object_ids: list[str]


class QueryFeatures(NamedTuple):
    """What ranking needs of a query: a stored scan's features or a search's."""

    descriptors: dict[str, list[float]]  # registry key -> vector
    best_view_sha256: str
    flat_boundary_fraction: float

    @classmethod
    def of(cls, features: dict[str, Any]) -> QueryFeatures:
        """From a search job's result: each descriptor under its key, beside the two
        scalars."""
        return cls(
            {key: list(features[key]) for key in DESCRIPTORS if key in features},
            str(features["best_view_sha256"]),
            float(features["flat_boundary_fraction"]),
        )


class Ranking(NamedTuple):
    matches: list[Match]
    reranked: Reranked | None  # how SIFT flow re-ranked, for method=siftflow
    cached: bool = False  # served from the ranking cache (no work done for this request)


class SimilarityService:
    def __init__(self, session: Session, base_iri: str, *, cache_entries: int = 0) -> None:
        self.session = session
        self.features_of = FeaturesRepository(session)
        self.base = base_iri
        self.cache_entries = cache_entries

    def unseen_scans(self) -> frozenset[str]:
        """Scans the session's viewer may not see: left out of every guess's evidence."""
        return hidden_ids(self.session, Scan)

    # --- features ------------------------------------------------------------------------

    def store_features(
        self,
        scan_id: str,
        job_id: str,
        *,
        descriptors: dict[str, Sequence[float]],
        flat_boundary_fraction: float,
        best_view_sha256: str,
    ) -> None:
        """Keep a scan's latest analysis: every registered descriptor must be there."""
        missing = [key for key in DESCRIPTORS if key not in descriptors]
        if missing:
            raise ValueError(f"the analysis lacks descriptors {missing}")
        self.features_of.put(
            scan_id,
            job_id,
            {key: [float(x) for x in vector] for key, vector in descriptors.items()},
            float(flat_boundary_fraction),
            best_view_sha256,
        )

    def features(self, scan_id: str) -> ScanFeatures:
        if not self.features_of.scan_exists(scan_id):
            raise NotFound(f"no scan {scan_id}")
        row = self.features_of.get(scan_id)
        if row is None:
            raise Conflict(
                f"scan {scan_id} has not been analysed yet; see GET /scans/{scan_id}/analysis"
            )
        return row

    # --- ranking -------------------------------------------------------------------------

    def similar(
        self, scan_id: str, *, k: int, method: str, reranker: Reranker | None = None,
        prefilter: int = SIFTFLOW_PREFILTER, admit: Admission | None = None,
    ) -> Ranking:  # fmt: skip
        """The k analysed scans nearest to ``scan_id`` by ``method`` (nearest first)."""
        row = self.features(scan_id)
        query = QueryFeatures(
            dict(row.descriptors), row.best_view_sha256, row.flat_boundary_fraction
        )
        return self.rank(
            query, k=k, method=method, reranker=reranker, prefilter=prefilter, exclude=scan_id,
            query_id=f"scan:{scan_id}:{row.job_id}", admit=admit,
        )  # fmt: skip

    def rank(
        self, query: QueryFeatures, *, k: int, method: str, reranker: Reranker | None = None,
        prefilter: int = SIFTFLOW_PREFILTER, exclude: str | None = None,
        query_id: str | None = None, admit: Admission | None = None,
    ) -> Ranking:  # fmt: skip
        """The k analysed scans nearest to a query's features by ``method``.

        A method that re-ranks (``siftflow``) ranks by its own distance only as a prefilter
        (numpy brute force) and keeps the ``prefilter`` nearest (at least k), which
        ``reranker`` aligns; ``admit`` is entered around that
        work (it may refuse it). With a ``query_id`` (what the features belong to: a scan's
        analysis, a search) the ranking is cached until the collection changes."""
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}")
        ranking = METHODS[method]
        if ranking.descriptor not in query.descriptors:
            raise Conflict(
                f"the query was analysed before the method {method!r} existed, so it has no "
                f"{ranking.descriptor!r} descriptor: analyse the scan again "
                "(POST /scans/{id}/analyses), or rank by another method"
            )
        stamp = self.features_of.stamp()
        labels = self.features_of.labels_stamp() if ranking.learns else None
        considered = max(prefilter, k) if ranking.reranks else None
        # scans the viewer may not see are never ranked (no gap where they would be)
        hidden = hidden_ids(self.session, Scan)
        key = (
            _database(self.features_of), query_id, exclude, hidden, method, considered, stamp,
            labels,
        )  # fmt: skip
        cached = RANKINGS.get(key) if query_id is not None and self.cache_entries else None
        if cached is not None:
            return self._matches(*cached, k=k, cached=True)
        vector = np.asarray(query.descriptors[ranking.descriptor], dtype=np.float64)
        scan_ids, collection, views = COLLECTIONS.matrix(self.features_of, method, stamp)
        if exclude is not None and exclude in scan_ids:
            keep_rows = np.array([sid != exclude for sid in scan_ids])
            collection = collection[keep_rows]
            scan_ids = [sid for sid, keep in zip(scan_ids, keep_rows, strict=True) if keep]
            views = [v for v, keep in zip(views, keep_rows, strict=True) if keep]
        if not scan_ids:
            return Ranking([], None)
        unseen = np.array([sid in hidden for sid in scan_ids]) if hidden else None
        reranked = None
        if ranking.reranks:
            if reranker is None:
                raise ValueError(f"{method} needs a reranker")
            coarse = ranking.distance(vector, collection)
            if unseen is not None:
                coarse[unseen] = np.inf  # not aligned: the prefilter's places go to others
            keep = np.argsort(coarse, kind="stable")[:considered]
            with admit() if admit is not None else nullcontext():
                reranked = reranker(query.best_view_sha256, [views[i] for i in keep])
            distances = np.full(len(scan_ids), np.inf)
            distances[keep] = reranked.distances
        elif ranking.learns and labels is not None:
            metric = LEARNED.get(self.features_of, stamp, labels, scan_ids, collection, exclude)
            distances = (
                discriminant_distances(vector, collection, metric)
                if metric is not None
                else ranking.distance(vector, collection)
            )
        else:
            distances = ranking.distance(vector, collection)
        # the rest were never aligned; and no request asks for more than MAX_K, so an entry
        # stays small however large the collection
        order = np.argsort(distances, kind="stable")
        if unseen is not None:
            order = order[~unseen[order]]
        order = order[: considered or MAX_K]
        entry = ([scan_ids[i] for i in order], distances[order], reranked)
        if query_id is not None and self.cache_entries:
            RANKINGS.put(key, entry, self.cache_entries)
        return self._matches(*entry, k=k, cached=False)

    def _matches(
        self, ordered: list[str], distances: np.ndarray, reranked: Reranked | None, *, k: int,
        cached: bool,
    ) -> Ranking:  # fmt: skip
        ids = ordered[:k]
        objects = self.features_of.objects_of(ids)
        matches = [
            Match(sid, float(d), objects.get(sid, []))
            for sid, d in zip(ids, distances, strict=False)
        ]
        return Ranking(matches, reranked, cached)

    @staticmethod
    def _distances(query: ScanFeatures, rows: Sequence[ScanFeatures], method: str) -> np.ndarray:
        ranking = METHODS[method]
        key = ranking.descriptor
        collection = np.array([r.descriptors[key] for r in rows], dtype=np.float64)
        return ranking.distance(np.asarray(query.descriptors[key], dtype=np.float64), collection)

    # --- enrichment ----------------------------------------------------------------------

    def enrich(
        self, scan_id: str, *, k: int = 5, threshold: float = 0.5, method: str = ENRICHMENT_METHOD
    ) -> list[str]:
        """Write the guesses about a scan (or its object) that pass ``threshold``; returns the
        ids of the suggestions made (their graphs are pushed once committed). Terms the record
        already has, or that were suggested before (pending, accepted or rejected), are not
        suggested again."""
        query = self.features(scan_id)
        own_objects = set(self.features_of.objects_of([scan_id]).get(scan_id, []))
        target_object = next(iter(own_objects)) if len(own_objects) == 1 else None
        record = {}
        if target_object is not None:
            obj = self.features_of.heritage_object(target_object)
            record = dict(obj.record) if obj is not None else {}
        guesses: list[AssignmentIn] = []

        key = METHODS[method].descriptor
        # scans analysed before the method's descriptor was registered cannot vote (or ask)
        labelled = [
            (row, rec)
            for row, rec in self.features_of.labelled_neighbours(scan_id, own_objects)
            if key in row.descriptors and key in query.descriptors
        ]
        rows = [row for row, _ in labelled]
        distances = self._distances(query, rows, method) if rows else np.zeros(0)
        novelty = METHODS[method].novelty_distance
        # unlike anything labelled (a bust among mouldings): no neighbour can vouch for a term
        familiar = len(rows) > 0 and (novelty is None or float(distances.min()) <= novelty)
        if familiar:
            for facet in ("patterns", "motifs", "style"):
                labels = [labels_by_facet(rec)[facet] for _, rec in labelled]
                shares = vote_labels(labels, distances, k=k)
                calibration = METHODS[method].calibrations.get(facet)
                votes = (
                    calibrate_votes(shares, labels, distances, calibration, k=k)
                    if calibration is not None
                    else shares
                )
                evidence = self._evidence(shares, votes, labels, rows, distances, method)
                if calibration is not None:
                    evidence.calibration = f"logistic: {calibration.fitted_on}"[:200]
                for vote in votes:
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
                            evidence,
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
        made: list[str] = []
        for guess in guesses:
            if not self._already(record, guess, scan_id):
                made.append(assignments.record(guess).assignment.id)
        return made

    def refresh(self, object_id: str, *, k: int, threshold: float) -> list[str]:
        """Enrich every analysed scan of the object again."""
        if self.features_of.heritage_object(object_id) is None:
            raise NotFound(f"no object {object_id}")
        scans = self.features_of.analysed_scans_of(object_id)
        if not scans:
            raise Conflict(f"no scan of object {object_id} has been analysed yet")
        made: list[str] = []
        for scan_id in scans:
            made += self.enrich(scan_id, k=k, threshold=threshold)
        return made

    @staticmethod
    def _guess(
        facet: str, term: str, confidence: float, method: str, neighbours: list[str],
        scan_id: str, object_id: str | None, evidence: Evidence | None = None,
    ) -> AssignmentIn:  # fmt: skip
        target = {"object_id": object_id} if object_id else {"scan_id": scan_id}
        return AssignmentIn(
            **target,
            facet=facet,  # type: ignore[arg-type]
            term=term,
            confidence=round(float(confidence), 4),
            method=method,
            neighbours=neighbours,
            evidence=evidence or Evidence(),
        )

    @staticmethod
    def _evidence(
        shares: Sequence[Vote], votes: Sequence[Vote], labels: Sequence[Sequence[str]],
        rows: Sequence[ScanFeatures], distances: np.ndarray, method: str,
    ) -> Evidence:  # fmt: skip
        """The whole vote (each term's share and, where calibrated, its confidence; most
        confident first) and every neighbour that took part in it, nearest first (cut to the
        evidence's bounds: records may carry many terms)."""
        share = {v.term: v.confidence for v in shares}
        calibrated = shares is not votes
        voters = sorted({i for vote in votes for i in vote.voters}, key=lambda i: distances[i])
        return Evidence(
            votes=[
                VoteShare(
                    term=v.term,
                    share=round(share[v.term], 4),
                    confidence=round(v.confidence, 4) if calibrated else None,
                )
                for v in [v for v in votes if len(v.term) <= MAX_EVIDENCE_TERM][:MAX_EVIDENCE_VOTES]
            ],
            neighbours=[
                NeighbourEvidence(
                    scan_id=rows[i].scan_id,
                    distance=round(float(distances[i]), 6),
                    terms=sorted(t for t in set(labels[i]) if len(t) <= MAX_EVIDENCE_TERM)[
                        :MAX_EVIDENCE_VOTES
                    ],
                )
                for i in voters[:MAX_EVIDENCE_NEIGHBOURS]
                if np.isfinite(distances[i])
            ],
            method_version=f"{method} {METHODS[method].version}",
        )

    def _already(self, record: dict[str, object], guess: AssignmentIn, scan_id: str) -> bool:
        """Curated already, or guessed before about the object or this scan (a guess made
        while the scan had no record counts too)."""
        curated = record.get(guess.facet)
        if curated == guess.term or (isinstance(curated, list) and guess.term in curated):
            return True
        return self.features_of.guessed_before(guess.facet, guess.term, scan_id, guess.object_id)

    def suggestions(self, object_id: str) -> list[AttributeAssignment]:
        """Pending guesses about the object or about any of its scans."""
        if self.features_of.heritage_object(object_id) is None:
            raise NotFound(f"no object {object_id}")
        return self.features_of.pending_about(object_id)
