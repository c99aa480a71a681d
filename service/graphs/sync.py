"""Keeps the triple store's named graphs in step with the database (the system of record).

Every change writes a `GraphOutbox` row in its own transaction. After the commit the change
is pushed at once; if the store is down the row stays and the sweeper replays it later, and
`heritage rdf rebuild` regenerates every graph from scratch. A push rebuilds the graph from
the current rows, so replays are idempotent, and it holds the subject's row lock while it
writes, so an older state can never overwrite a newer one in the store.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from datetime import timedelta

from rdflib import Graph
from rdflib.plugins.serializers.nt import _nt_row  # N-Triples escaping, without a graph
from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session, sessionmaker

from ontology.mapping import record_to_triples
from ontology.records import ObjectRecord, withheld_for
from ontology.vocabulary import load_crmdig_alignment, load_vocabulary
from service.access.inherit import record_access
from service.access.levels import PRIVATE, Access
from service.assignments.models import AttributeAssignment
from service.db import utcnow
from service.graphs.build import build_graph
from service.graphs.kinds import (
    ASSIGNMENT,
    OBJECT,
    SCAN,
    SUBJECT_IRI,
    VOCABULARY_GRAPH,
    graph_iri,
)
from service.graphs.models import GraphOutbox
from service.graphs.repository import OutboxRepository
from service.objects.models import HeritageObject
from service.rdf.store import StoreRejected, StoreUnavailable, TripleStore
from service.scans.models import Scan

log = logging.getLogger(__name__)

#: A push the store could not take (down, slow, 5xx) is retried after 15 s, 30 s, 1 min, ...
#: capped at an hour; after RETRY_LIMIT failures (about 4 h in all) it is a dead letter.
#: A graph the store refuses (4xx) is dead at once: the same graph would be refused again.
RETRY_BASE_SECONDS = 15.0
RETRY_CAP_SECONDS = 3600.0
RETRY_LIMIT = 12


def retry_delay(attempts: int) -> timedelta:
    """How long after its ``attempts``-th failure an entry waits before the next push."""
    seconds = RETRY_BASE_SECONDS * 2.0 ** max(attempts - 1, 0)
    return timedelta(seconds=min(seconds, RETRY_CAP_SECONDS))


class GraphSync:
    """Writes each subject's graph into every dataset of the store, as that dataset's
    audience may see it: ``store`` is the whole collection (curators), ``audiences`` the
    datasets of lower levels (1: any key, 0: anyone), when the store has them."""

    def __init__(
        self,
        store: TripleStore,
        sessions: sessionmaker[Session],
        base: str,
        audiences: Mapping[int, TripleStore] | None = None,
    ) -> None:
        self.sessions = sessions
        self.base = base
        self.datasets: dict[int, TripleStore] = {PRIVATE: store, **(audiences or {})}

    @property
    def store(self) -> TripleStore:
        """The whole collection's dataset."""
        return self.datasets[PRIVATE]

    @store.setter
    def store(self, store: TripleStore) -> None:
        self.datasets[PRIVATE] = store

    def publish_vocabulary(self) -> None:
        """Put the concept schemes (and the CRMdig alignment) in the store, so queries can
        use labels and schemes."""
        graph = Graph()
        graph += load_vocabulary()
        graph += load_crmdig_alignment()
        data = graph.serialize(format="nt", encoding="utf-8")
        for store in self.datasets.values():
            store.put_graph(VOCABULARY_GRAPH, data)

    def push(self, entry_ids: Iterable[int]) -> bool:
        """Write the graphs of these outbox entries; True when the store took all of them."""
        all_pushed = True
        for entry_id in entry_ids:
            all_pushed &= self._push_one(entry_id)
        return all_pushed

    def new_graphs(
        self, records: Iterable[tuple[str, ObjectRecord]]
    ) -> tuple[list[str], dict[int, bytes]]:
        """The ids and, per dataset, the N-Quads of objects just created in bulk (see
        `store_new`): each record as that dataset's audience may see it."""
        rows = list(records)
        linked = {link.scan for _, record in rows for link in record.scans}
        sources = {record.made_from for _, record in rows if record.made_from}
        now = utcnow()
        access: dict[str, Access] = {}  # of what the records name (ids are distinct)
        with self.sessions() as session:
            for model, ids in ((Scan, linked), (HeritageObject, sources)):
                table = model.__table__.c
                named = select(table.id, table.access_level, table.public_from)
                for row_id, level, end in session.execute(named.where(table.id.in_(ids))):
                    access[row_id] = Access(level or 0, end)

        def seen(row_id: str | None, level: int) -> bool:
            return row_id is None or access.get(row_id, Access()).visible_to(level, now)

        quads: dict[int, list[str]] = {level: [] for level in self.datasets}
        for object_id, record in rows:
            # An N-Triples line becomes an N-Quads line by naming the graph before its ' .'.
            suffix = f" <{graph_iri(self.base, OBJECT, object_id)}> .\n"
            own = record_access(record)
            # by the shown record, kept alive so its id is not reused: most are one for all
            lines: dict[int, tuple[ObjectRecord, list[str]]] = {}
            for level in self.datasets:
                if not own.visible_to(level, now):
                    continue
                shown = withheld_for(record, level)  # the same record when nothing is
                if not seen(shown.made_from, level) or not all(
                    seen(link.scan, level) for link in shown.scans
                ):
                    shown = shown.model_copy(
                        update={
                            "scans": [link for link in shown.scans if seen(link.scan, level)],
                            "made_from": shown.made_from if seen(shown.made_from, level) else None,
                        }
                    )
                if id(shown) not in lines:
                    triples = record_to_triples(shown, base=self.base, object_id=object_id)
                    lines[id(shown)] = (shown, [_nt_row(t)[:-3] + suffix for t in triples])
                quads[level] += lines[id(shown)][1]
        return [object_id for object_id, _ in rows], {
            level: "".join(lines).encode() for level, lines in quads.items()
        }

    def store_new(self, ids: list[str], nquads: dict[int, bytes]) -> bool:
        """Add new objects' graphs in one request per dataset and clear their outbox entries;
        on failure the entries stay, and the replay replaces whatever part was written."""
        try:
            for level, data in nquads.items():
                if data:
                    self.datasets[level].add_quads(data, bulk=True)
        except (StoreUnavailable, StoreRejected) as exc:
            log.warning("bulk graph write failed (%s); the outbox will replay it", exc)
            return False
        with self.sessions() as session:
            session.execute(
                delete(GraphOutbox).where(
                    GraphOutbox.subject_kind == OBJECT, GraphOutbox.subject_id.in_(ids)
                )
            )
            session.commit()
        return True

    def replay(
        self, limit: int = 500, *, older_than_seconds: float = 0.0, due_only: bool = False
    ) -> int:
        """Push what earlier pushes could not; returns how many entries are still pending.

        The sweeper leaves young entries alone (their own request or import is pushing them)
        and, with ``due_only``, entries still in their backoff. Asked directly (`heritage rdf
        replay`, once the store is back) it pushes every live entry at once. Dead letters
        wait for `heritage rdf retry` or a new change of their subject.
        """
        with self.sessions() as session:
            now = utcnow()
            cutoff = now - timedelta(seconds=older_than_seconds)
            due = now if due_only else None
            entries = OutboxRepository(session).pending(limit, created_before=cutoff, due_at=due)
            ids = [e.id for e in entries]
        self.push(ids)
        with self.sessions() as session:
            return OutboxRepository(session).count()

    def _push_one(self, entry_id: int) -> bool:
        with self.sessions() as session:
            # Take the write lock (SQLite) and the subject's row lock (PostgreSQL) first: a
            # concurrent change of the subject waits until its older state is in the store.
            claimed = session.execute(
                update(GraphOutbox)
                .where(GraphOutbox.id == entry_id)
                .values(attempts=GraphOutbox.attempts + 1)
            )
            if claimed.rowcount != 1:  # type: ignore[attr-defined]
                return True  # already replayed by someone else
            entry = session.get(GraphOutbox, entry_id)
            assert entry is not None
            kind, subject_id = entry.subject_kind, entry.subject_id
            key = {OBJECT: HeritageObject.id, SCAN: Scan.id, ASSIGNMENT: AttributeAssignment.id}[
                kind
            ]
            session.execute(select(key).where(key == subject_id).with_for_update())
            iri = graph_iri(self.base, kind, subject_id)
            try:
                for level, store in self.datasets.items():
                    graph = build_graph(session, self.base, kind, subject_id, level)
                    if graph is None:  # gone, or not for this audience (any more)
                        store.delete_graph(iri)
                    else:
                        store.put_graph(iri, graph.serialize(format="nt", encoding="utf-8"))
            except (StoreUnavailable, StoreRejected) as exc:
                entry.last_error = f"{type(exc).__name__}: {exc}"[:1000]
                now = utcnow()
                if isinstance(exc, StoreRejected) or entry.attempts >= RETRY_LIMIT:
                    entry.dead_at = now
                    log.error(
                        "graph %s not written (%s) after %d attempt(s): a dead letter; "
                        "`heritage rdf status` lists it",
                        iri,
                        exc,
                        entry.attempts,
                    )
                else:
                    entry.next_attempt_at = now + retry_delay(entry.attempts)
                    log.warning(
                        "graph %s not written (%s); retried after %s",
                        iri,
                        exc,
                        entry.next_attempt_at.isoformat(timespec="seconds"),
                    )
                session.commit()
                return False
            OutboxRepository(session).done(kind, subject_id, entry_id)
            session.commit()
            return True

    def collection_is_empty(self) -> bool:
        with self.sessions() as session:
            return not (
                session.scalar(select(HeritageObject.id).limit(1))
                or session.scalar(select(Scan.id).limit(1))
            )

    def fill_empty_audiences(self) -> list[int]:
        """Rebuild each audience's dataset that holds no subject's graph while the collection
        has subjects: a store that predates the datasets, or one whose data was lost. The
        levels rebuilt."""
        if self.collection_is_empty():
            return []
        empty = [
            level
            for level, store in self.datasets.items()
            if level != PRIVATE
            and not store.ask(
                f"ASK {{ GRAPH ?g {{ ?s ?p ?o }} FILTER(?g != <{VOCABULARY_GRAPH}>) }}"
            )
        ]
        if empty:
            log.warning("rebuilding the empty dataset(s) of level(s) %s from the database", empty)
            self.rebuild(levels=empty)
        return empty

    def rebuild(self, levels: Iterable[int] | None = None) -> RebuildReport:
        """Write every graph again from the database, one graph at a time, then remove the
        graphs of subjects the database no longer has.

        Nothing is dropped first: each graph is replaced whole (a Graph Store PUT), so a graph
        the store refuses keeps its old content, and a store that goes down mid-way leaves
        every graph either old or new (``StoreUnavailable`` then propagates). The outbox
        entries the rebuild covered are cleared, except a refused subject's, which becomes a
        dead letter naming the store's reason. With ``levels``, only those datasets are
        rebuilt and the outbox is left as it is (the others may still miss its changes).
        """
        chosen = set(self.datasets) if levels is None else set(levels)
        with self.sessions() as session:
            # Entries written after this point describe changes this rebuild may not see.
            last_entry = session.scalar(select(func.max(GraphOutbox.id))) or 0
        report = RebuildReport()
        self.publish_vocabulary()
        refused_subjects: dict[tuple[str, str], str] = {}
        with self.sessions() as session:
            subjects = [(OBJECT, i) for i in session.scalars(select(HeritageObject.id))]
            subjects += [(SCAN, i) for i in session.scalars(select(Scan.id))]
            subjects += [(ASSIGNMENT, i) for i in session.scalars(select(AttributeAssignment.id))]
        for level, store in self.datasets.items():
            if level not in chosen:
                continue
            expected = {VOCABULARY_GRAPH}
            with self.sessions() as session:
                for kind, subject_id in subjects:
                    graph = build_graph(session, self.base, kind, subject_id, level)
                    if graph is None:
                        continue
                    iri = graph_iri(self.base, kind, subject_id)
                    expected.add(iri)
                    try:
                        store.put_graph(iri, graph.serialize(format="nt", encoding="utf-8"))
                    except StoreRejected as exc:
                        report.refused.append((iri, exc.message))
                        refused_subjects[(kind, subject_id)] = f"StoreRejected: {exc}"[:1000]
                        continue
                    report.written += level == max(chosen)  # a subject counts once
            stale = [iri for iri in self._stored_graphs(store) if iri not in expected]
            with self.sessions() as session:
                # a subject written since the listing above has its own, current graph
                stale = [iri for iri in stale if not self._wanted_now(session, iri, level)]
            for iri in stale:
                store.delete_graph(iri)
            report.removed += len(stale)
        if chosen != set(self.datasets):
            return report
        with self.sessions() as session:
            session.execute(delete(GraphOutbox).where(GraphOutbox.id <= last_entry))
            now = utcnow()
            for (kind, subject_id), error in refused_subjects.items():
                entry = OutboxRepository(session).add(kind, subject_id)
                entry.attempts, entry.last_error, entry.dead_at = 1, error, now
            session.commit()
        return report

    def _wanted_now(self, session: Session, iri: str, level: int) -> bool:
        """Whether the dataset of ``level`` should hold the graph ``iri`` by the rows now."""
        for kind in SUBJECT_IRI:
            prefix = graph_iri(self.base, kind, "x")[:-1]  # the IRI of an id, less the id
            subject_id = iri.removeprefix(prefix)
            if subject_id != iri and graph_iri(self.base, kind, subject_id) == iri:
                return build_graph(session, self.base, kind, subject_id, level) is not None
        return False

    def _stored_graphs(self, store: TripleStore) -> list[str]:
        """The named graphs in a dataset under the service's base IRI."""
        rows = store.select("SELECT DISTINCT ?g WHERE { GRAPH ?g { ?s ?p ?o } }")
        graphs = [row["g"]["value"] for row in rows if row.get("g", {}).get("type") == "uri"]
        return [iri for iri in graphs if iri.startswith(self.base)]


@dataclass
class RebuildReport:
    """What ``heritage rdf rebuild`` did: graphs written, refused (with the store's reason),
    and stale graphs removed."""

    written: int = 0
    refused: list[tuple[str, str]] = field(default_factory=list)
    removed: int = 0
