"""The graph outbox never retries silently forever: bounded backoff, dead letters that show in
/health, /metrics and `heritage rdf status`, and a rebuild that keeps what the store refuses."""

from __future__ import annotations

import subprocess
import sys
from datetime import timedelta
from typing import Any

from rdflib import URIRef

from ontology.namespaces import CRM, HER
from service.db import utcnow
from service.graphs.models import GraphOutbox
from service.graphs.sync import RETRY_LIMIT, retry_delay
from service.rdf.store import TripleStore
from tests.conftest import REPO_ROOT
from tests.service.test_objects import buck_record, create, stored_graph


class RefusingStore:
    """The real store, but one graph's content is replaced by a line it refuses (a space in
    an IRI), so the refusal is the store's own answer."""

    def __init__(self, store: TripleStore, refused_iri: str) -> None:
        self._store, self._refused = store, refused_iri

    def put_graph(self, graph_iri: str, data: bytes, **options: Any) -> Any:
        if graph_iri == self._refused:
            data = b"<http://example.org/a b> <http://example.org/p> <http://example.org/o> .\n"
        return self._store.put_graph(graph_iri, data, **options)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._store, name)


def _entries(session_factory: Any) -> list[GraphOutbox]:
    with session_factory() as session:
        return list(session.query(GraphOutbox).order_by(GraphOutbox.id))


def _change_materials(client: Any, auth: Any, buck: dict[str, Any], materials: list[str]) -> bool:
    """PUT the buck with other materials; whether the store took the graph at once."""
    changed = client.put(
        f"/objects/{buck['id']}",
        headers=auth("curator"),
        json=buck_record() | {"materials": materials},
    )
    assert changed.status_code == 200, changed.text
    return bool(changed.json()["rdf_synced"])


def _rdf(stack: Any, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "service.cli", "rdf", *args],
        env=stack.child_env(),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )


def test_retries_back_off_and_end_as_a_dead_letter(client, auth, session_factory, stack) -> None:  # type: ignore[no-untyped-def]
    assert [retry_delay(n).total_seconds() for n in (1, 2, 3)] == [15.0, 30.0, 60.0]
    assert retry_delay(40) == timedelta(hours=1)
    buck = create(client, auth, buck_record())
    sync = client.app.state.graph_sync
    live = sync.store
    sync.store = TripleStore.for_oxigraph("http://127.0.0.1:9")  # nothing listens there
    try:
        assert _change_materials(client, auth, buck, ["softwood"]) is False
        (entry,) = _entries(session_factory)
        assert entry.attempts == 1 and entry.dead_at is None
        assert entry.next_attempt_at > utcnow() + timedelta(seconds=10)
        assert sync.replay(due_only=True) == 1  # as the sweeper does
        assert _entries(session_factory)[0].attempts == 1  # not due yet: not tried again
        # each failure waits longer; the last one makes it a dead letter
        for attempt in range(2, RETRY_LIMIT + 1):
            with session_factory() as session:
                session.query(GraphOutbox).update({"next_attempt_at": utcnow()})
                session.commit()
            sync.replay(due_only=True)
            (entry,) = _entries(session_factory)
            assert entry.attempts == attempt
        assert entry.dead_at is not None and "StoreUnavailable" in entry.last_error
        assert sync.replay() == 0  # dead letters are not replayed
    finally:
        sync.store.close()
        sync.store = live

    health = client.get("/health").json()
    assert health["graph_outbox"] == {"pending": 0, "dead": 1}
    assert health["status"] == "degraded"
    assert 'heritage_graph_outbox_entries{state="dead"} 1' in client.get("/metrics").text
    status = _rdf(stack, "status")
    assert status.returncode == 1
    assert f"dead     object     {buck['id']}  attempts {RETRY_LIMIT}" in status.stdout

    # `heritage rdf retry` makes it live again, and the store (up again) takes it
    retried = _rdf(stack, "retry")
    assert retried.returncode == 0, retried.stderr
    assert "1 dead letter(s) made live again" in retried.stdout
    assert "0 graph change(s) still pending" in retried.stdout
    graph = stored_graph(client, buck["iri"])
    assert graph is not None
    assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["softwood"]) in graph
    assert client.get("/health").json()["graph_outbox"] == {"pending": 0, "dead": 0}


def test_a_refused_graph_is_dead_at_once_and_a_new_change_clears_it(
    client, auth, session_factory
) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    sync = client.app.state.graph_sync
    live = sync.store
    sync.store = RefusingStore(live, buck["iri"])
    try:
        assert _change_materials(client, auth, buck, ["softwood"]) is False
        (entry,) = _entries(session_factory)
        assert entry.attempts == 1 and entry.dead_at is not None
        assert "StoreRejected" in entry.last_error
    finally:
        sync.store = live
    # the next change of the record pushes it and clears the dead letter before it
    again = client.put(f"/objects/{buck['id']}", headers=auth("curator"), json=buck_record())
    assert again.status_code == 200, again.text
    assert again.json()["rdf_synced"] is True
    assert _entries(session_factory) == []


def test_rebuild_keeps_a_refused_graph_and_removes_stale_ones(
    client, auth, session_factory
) -> None:  # type: ignore[no-untyped-def]
    kept = create(client, auth, buck_record("GJS-B-001"))
    refused = create(client, auth, buck_record("GJS-B-002"))
    sync = client.app.state.graph_sync
    live = sync.store
    stale_iri = f"{client.app.state.settings.base_iri}objects/deleted-long-ago"
    live.put_graph(stale_iri, f'<{stale_iri}> <{CRM["P3_has_note"]}> "gone" .\n'.encode())
    before = stored_graph(client, refused["iri"])
    assert before is not None
    sync.store = RefusingStore(live, refused["iri"])
    try:
        report = sync.rebuild()
    finally:
        sync.store = live
    assert report.written == 1
    assert [iri for iri, _ in report.refused] == [refused["iri"]]
    assert "IRI" in report.refused[0][1]  # the store's own reason
    assert report.removed == 1
    assert stored_graph(client, stale_iri) is None
    assert stored_graph(client, kept["iri"]) is not None
    after = stored_graph(client, refused["iri"])
    assert after is not None and len(after) == len(before)  # the old content, untouched
    (entry,) = _entries(session_factory)
    assert entry.subject_id == refused["id"] and entry.dead_at is not None


def test_a_rebuild_keeps_the_graph_of_a_record_created_while_it_ran(
    client, auth, monkeypatch
) -> None:  # type: ignore[no-untyped-def]
    """A rebuild lists the subjects, writes their graphs, then removes the graphs of subjects
    it did not list. A record created in between (an import while start-up refills an empty
    dataset: seen in the fault suite) has its own graph by then, which must stay."""
    create(client, auth, buck_record("GJS-B-001"))
    sync = client.app.state.graph_sync
    listed = sync._stored_graphs
    created: list[dict[str, Any]] = []

    def listing_after_a_new_record(store: TripleStore) -> list[str]:
        if not created:  # once: the record and its graph land after the subjects were listed
            created.append(create(client, auth, buck_record("GJS-B-002")))
        return listed(store)  # type: ignore[no-any-return]

    monkeypatch.setattr(sync, "_stored_graphs", listing_after_a_new_record)
    report = sync.rebuild()
    assert report.removed == 0
    for store in sync.datasets.values():
        assert store.get_graph(created[0]["iri"]) is not None
