"""The SPARQL leak suite: query shapes that try to reach restricted graphs (named graphs,
FROM / FROM NAMED, the protocol's dataset, the union default graph, DESCRIBE, property paths,
aggregates, filters) return nothing an audience may not see, from the real store's datasets.
Each shape is also run with keys that may see more, so a shape that finds nothing at all does
not pass for the wrong reason."""

from __future__ import annotations

import io
import json
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.service.test_objects import buck_record
from tests.service.test_visibility import ply_bytes

Auth = Callable[[str], dict[str, str]]
CRM = "http://www.cidoc-crm.org/cidoc-crm/"
# What each audience must never see, by marker: one per setting below.
MARKERS = {
    "restricted": "SECRETRESTRICTED",
    "private": "SECRETPRIVATE",
    "embargoed": "SECRETEMBARGOED",
    "storage": "SECRETSTORAGE",  # a private field of a public record
    "scan": "secretscan",  # a private scan's filename, linked from the public record
}
MAY_SEE = {
    "anonymous": set(),
    "researcher": {"restricted", "embargoed"},
    "curator": set(MARKERS),
}


@pytest.fixture
def collection(client: TestClient, auth: Auth) -> dict[str, str]:
    curator = auth("curator")
    scan = client.post(
        "/scans",
        headers=curator,
        data={"visibility": "private"},
        files={"file": (f"{MARKERS['scan']}.ply", io.BytesIO(ply_bytes(7.0)), "model/ply")},
    ).json()
    records = {
        "public": buck_record("SPQ-0")
        | {
            "title": "An open buck",
            "storage_location": f"Strong room {MARKERS['storage']}",
            "field_visibility": {"storage_location": "private"},
            "scans": [{"scan": scan["id"]}],
        },
        "restricted": buck_record("SPQ-1")
        | {"title": f"Buck {MARKERS['restricted']}", "visibility": "restricted"},
        "private": buck_record("SPQ-2")
        | {"title": f"Buck {MARKERS['private']}", "visibility": "private"},
        "embargoed": buck_record("SPQ-3")
        | {
            "title": f"Buck {MARKERS['embargoed']}",
            "visibility": "restricted",
            "embargo_until": "2999-01-01",
        },
    }
    iris = {"scan": scan["id"]}
    for name, record in records.items():
        response = client.post("/objects", headers=curator, json=record)
        assert response.status_code == 201 and response.json()["rdf_synced"], response.text
        iris[name] = response.json()["iri"]
    return iris


def shapes(iris: dict[str, str]) -> list[tuple[str, dict[str, Any]]]:
    """(query, protocol dataset parameters): at least 20 shapes."""
    r, p, e = iris["restricted"], iris["private"], iris["embargoed"]
    title = f"<{CRM}P102_has_title>/<{CRM}P190_has_symbolic_content>"
    none: dict[str, Any] = {}
    return [
        ("SELECT * WHERE { ?s ?p ?o }", none),
        ("SELECT * WHERE { GRAPH ?g { ?s ?p ?o } }", none),
        (f"SELECT * FROM <{r}> FROM <{p}> WHERE {{ ?s ?p ?o }}", none),
        (f"SELECT * FROM NAMED <{r}> FROM NAMED <{p}> WHERE {{ GRAPH ?g {{ ?s ?p ?o }} }}", none),
        (f"SELECT * WHERE {{ GRAPH <{r}> {{ ?s ?p ?o }} }}", none),
        (f"SELECT * WHERE {{ GRAPH <{p}> {{ ?s ?p ?o }} }}", none),
        (f"DESCRIBE <{r}>", none),
        (f"DESCRIBE <{p}> <{e}>", none),
        ("DESCRIBE ?s WHERE { ?s ?p ?o }", none),
        ("CONSTRUCT { ?s ?p ?o } WHERE { ?s ?p ?o }", none),
        ("CONSTRUCT { ?s ?p ?o } WHERE { GRAPH ?g { ?s ?p ?o } }", none),
        (f"SELECT ?o WHERE {{ <{r}> (<urn:x:nothing>|!<urn:x:nothing>)* ?o }}", none),
        (f"SELECT ?o WHERE {{ <{p}> (!<urn:x:nothing>)+ ?o }}", none),
        (f"SELECT ?s ?t WHERE {{ ?s {title} ?t }}", none),
        (
            f"SELECT ?t WHERE {{ ?t ^<{CRM}P190_has_symbolic_content>/^<{CRM}P102_has_title> ?s }}",
            none,
        ),
        ("SELECT ?g (COUNT(*) AS ?n) WHERE { GRAPH ?g { ?s ?p ?o } } GROUP BY ?g", none),
        ("SELECT (GROUP_CONCAT(STR(?o); separator=' ') AS ?all) WHERE { ?s ?p ?o }", none),
        ("SELECT * WHERE { ?s ?p ?o FILTER(CONTAINS(LCASE(STR(?o)), 'secret')) }", none),
        ("SELECT * WHERE { { ?s ?p ?o } UNION { GRAPH ?g { ?s ?p ?o } } }", none),
        (f"SELECT * WHERE {{ VALUES ?s {{ <{r}> <{p}> <{e}> }} ?s ?p ?o }}", none),
        (f"SELECT * WHERE {{ OPTIONAL {{ <{r}> ?p ?o }} }}", none),
        ("SELECT * WHERE { ?s ?p ?o }", {"default-graph-uri": [r, p, e]}),
        ("SELECT * WHERE { GRAPH ?g { ?s ?p ?o } }", {"named-graph-uri": [r, p, e]}),
        ("SELECT DISTINCT ?loc WHERE { ?x <" + CRM + "P55_has_current_location> ?loc }", none),
        (
            f"SELECT ?o WHERE {{ ?s <{CRM}P138i_has_representation>|^<{CRM}P138_represents> ?o }}",
            none,
        ),
    ]


def asks(iris: dict[str, str]) -> list[str]:
    """Yes/no questions whose honest answer for an audience that may not see is 'no'."""
    return [
        f"ASK {{ <{iris['restricted']}> ?p ?o }}",
        f"ASK {{ GRAPH <{iris['private']}> {{ ?s ?p ?o }} }}",
        "ASK { ?s ?p ?o FILTER(CONTAINS(STR(?o), 'SECRETPRIVATE')) }",
    ]


def answer(client: TestClient, key: dict[str, str], query: str, params: dict[str, Any]) -> str:
    form = query.split(None, 1)[0].upper()
    accept = (
        "text/turtle" if form in ("DESCRIBE", "CONSTRUCT") else "application/sparql-results+json"
    )
    response = client.post(
        "/sparql", data={"query": query, **params}, headers=key | {"Accept": accept}
    )
    assert response.status_code == 200, (query, response.text)
    return response.text


def test_no_shape_reaches_what_its_audience_may_not_see(
    client: TestClient, auth: Auth, collection: dict[str, str]
) -> None:
    queries = shapes(collection)
    assert len(queries) >= 20
    hidden_iris = {
        "restricted": collection["restricted"],
        "private": collection["private"],
        "embargoed": collection["embargoed"],
        "scan": collection["scan"],
    }
    for viewer, may_see in MAY_SEE.items():
        key = {} if viewer == "anonymous" else auth(viewer)
        seen: set[str] = set()
        for query, params in queries:
            text = answer(client, key, query, params)
            found = {name for name, marker in MARKERS.items() if marker in text}
            found |= {name for name, iri in hidden_iris.items() if iri in text}
            leaked = found - may_see
            assert not leaked, (viewer, query, params, leaked)
            seen |= found
        # the same shapes do find what this viewer may see: the suite can fail
        assert seen == may_see, (viewer, seen)
    for question in asks(collection):
        anonymous = client.post(
            "/sparql",
            data={"query": question},
            headers={"Accept": "application/sparql-results+json"},
        ).json()["boolean"]
        curator = client.post(
            "/sparql",
            data={"query": question},
            headers=auth("curator") | {"Accept": "application/sparql-results+json"},
        ).json()["boolean"]
        assert (anonymous, curator) == (False, True), question


def test_an_object_made_private_leaves_the_public_dataset(
    client: TestClient, auth: Auth, collection: dict[str, str]
) -> None:
    query = "SELECT * WHERE { ?s ?p ?o FILTER(CONTAINS(STR(?o), 'An open buck')) }"
    assert "An open buck" in answer(client, {}, query, {})
    object_id = collection["public"].rsplit("/", 1)[1]
    closed = client.patch(
        f"/objects/{object_id}", headers=auth("curator"), json={"visibility": "private"}
    )
    assert closed.status_code == 200 and closed.json()["rdf_synced"], closed.text
    assert "An open buck" not in answer(client, {}, query, {})
    assert "An open buck" not in answer(client, auth("researcher"), query, {})
    assert "An open buck" in answer(client, auth("curator"), query, {})


def test_an_ended_embargo_opens_the_record_then_its_public_graph(
    client: TestClient, auth: Auth, session_factory
) -> None:  # type: ignore[no-untyped-def]
    from sqlalchemy import text

    record = buck_record("SPQ-9") | {"title": "Buck EMBARGOEND", "embargo_until": "2999-01-01"}
    created = client.post("/objects", headers=auth("curator"), json=record).json()
    query = "SELECT * WHERE { ?s ?p ?o FILTER(CONTAINS(STR(?o), 'EMBARGOEND')) }"
    assert client.get(f"/objects/{created['id']}").status_code == 404
    assert "EMBARGOEND" not in answer(client, {}, query, {})
    # the day comes: as if the clock had passed it (the record says yesterday)
    with session_factory() as session:
        session.execute(
            text("UPDATE objects SET public_from = :past, record = :record WHERE id = :id"),
            {
                "past": "2001-01-01 00:00:00+00:00",
                "record": json.dumps(created["record"] | {"embargo_until": "2001-01-01"}),
                "id": created["id"],
            },
        )
        session.commit()
    assert client.get(f"/objects/{created['id']}").status_code == 200  # reads: at once
    assert "EMBARGOEND" not in answer(client, {}, query, {})  # the dataset: at the sweep
    client.app.state.sweeper.sweep_once()  # type: ignore[attr-defined]
    assert "EMBARGOEND" in answer(client, {}, query, {})
    level = client.get(f"/objects/{created['id']}", headers=auth("curator")).json()
    assert level["record"]["embargo_until"] == "2001-01-01"


def test_an_empty_audience_dataset_is_rebuilt_from_the_database(
    client: TestClient, auth: Auth, collection: dict[str, str]
) -> None:
    """A store from before the datasets (or one that lost an audience's data) is filled at
    start-up from the rows, as `heritage rdf rebuild` would."""
    sync = client.app.state.graph_sync  # type: ignore[attr-defined]
    public = sync.datasets[0]
    public.update("DROP SILENT ALL")
    query = "SELECT * WHERE { ?s ?p ?o FILTER(CONTAINS(STR(?o), 'An open buck')) }"
    assert "An open buck" not in answer(client, {}, query, {})
    assert sync.fill_empty_audiences() == [0]  # the restricted one still had its graphs
    assert "An open buck" in answer(client, {}, query, {})
    assert not {m for m in MARKERS.values() if m in answer(client, {}, "SELECT * { ?s ?p ?o }", {})}
    assert sync.fill_empty_audiences() == []
