"""Collection records: JSON in, CIDOC-CRM graphs in the triple store, kept consistent."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient
from rdflib import Graph, URIRef
from rdflib.compare import isomorphic

from ontology.namespaces import CRM, CRMDIG, HER
from service.app import make_triple_store
from service.rdf.store import TripleStore
from tests.support import meshes
from tests.support.serve import REPO_ROOT

Auth = Callable[[str], dict[str, str]]
RDF_TYPES = ["text/turtle", "application/ld+json", "application/rdf+xml", "application/n-triples"]
RDFLIB_FORMAT = {
    "text/turtle": "turtle",
    "application/ld+json": "json-ld",
    "application/rdf+xml": "xml",
    "application/n-triples": "nt",
}


def buck_record(accession: str = "GJS-B-001") -> dict[str, Any]:
    return {
        "kind": "buck",
        "title": "Buck for an egg and dart cornice",
        "identifiers": [{"value": accession}],
        "materials": ["hardwood"],
        "techniques": ["carving"],
        "maker": {"name": "George Jackson and Sons"},
        "production_date": {"begin": "1815", "end": "1818"},
        "storage_location": "Store B, bay 4",
    }


def mould_record(buck_id: str, accession: str = "GJS-M-001") -> dict[str, Any]:
    return {
        "kind": "mould",
        "title": "Mould for an egg and dart cornice",
        "identifiers": [{"value": accession}],
        "materials": ["plaster"],
        "techniques": ["casting"],
        "made_from": buck_id,
        "maker": {"name": "George Jackson and Sons"},
        "production_date": {"begin": "1818", "end": "1820"},
    }


def moulding_record(mould_id: str, accession: str = "GJS-C-001") -> dict[str, Any]:
    return {
        "kind": "moulding",
        "title": "Egg and dart cornice, drawing room",
        "identifiers": [{"value": accession}],
        "description": "A run of cornice.",
        "historical_marks": "pencilled 'No. 7' on the back",
        "materials": ["plaster"],
        "techniques": ["casting"],
        "style": "regency",
        "patterns": ["egg-and-dart"],
        "motifs": ["egg", "dart"],
        "cross_section": "ovolo",
        "made_from": mould_id,
        "maker": {"name": "George Jackson and Sons"},
        "production_date": {"begin": "1820-05-01", "end": "1821"},
        "storage_location": "Store B, bay 4",
        "installation_locations": ["No. 7 Royal Crescent, Bath"],
    }


def create(client: TestClient, auth: Auth, record: dict[str, Any]) -> dict[str, Any]:
    response = client.post("/objects", headers=auth("curator"), json=record)
    assert response.status_code == 201, response.text
    return response.json()


def chain(client: TestClient, auth: Auth) -> tuple[dict, dict, dict]:  # type: ignore[type-arg]
    buck = create(client, auth, buck_record())
    mould = create(client, auth, mould_record(buck["id"]))
    moulding = create(client, auth, moulding_record(mould["id"]))
    return buck, mould, moulding


def stored_graph(client: TestClient, iri: str) -> Graph | None:
    store: TripleStore = client.app.state.triple_store  # type: ignore[attr-defined]
    return store.get_graph(iri)


def test_create_chain_writes_crm_graphs(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    assert moulding["rdf_synced"] is True
    assert moulding["record"]["patterns"] == ["egg-and-dart"]
    graph = stored_graph(client, moulding["iri"])
    assert graph is not None
    me, mould_iri = URIRef(moulding["iri"]), URIRef(mould["iri"])
    assert (me, CRM["P2_has_type"], HER["moulding"]) in graph
    production = graph.value(predicate=CRM["P108_has_produced"], object=me)
    assert production is not None
    assert (production, CRM["P16_used_specific_object"], mould_iri) in graph
    mould_graph = stored_graph(client, mould["iri"])
    assert mould_graph is not None
    mould_production = mould_graph.value(predicate=CRM["P108_has_produced"], object=mould_iri)
    assert (mould_production, CRM["P16_used_specific_object"], URIRef(buck["iri"])) in mould_graph


@pytest.mark.parametrize("media_type", RDF_TYPES)
def test_object_iri_negotiates_rdf(client, auth, media_type) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    response = client.get(f"/objects/{buck['id']}", headers={"Accept": media_type})
    assert response.status_code == 200
    assert response.headers["content-type"].startswith(media_type)
    assert response.headers["vary"] == "Accept, Authorization"  # the key decides what shows
    data = response.content
    if media_type == "application/ld+json":  # its @context is a URL of the service: inline it
        document = response.json()
        document["@context"] = client.get("/context.jsonld").json()["@context"]
        data = json.dumps(document).encode()
    graph = Graph().parse(data=data, format=RDFLIB_FORMAT[media_type])
    assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["hardwood"]) in graph


def test_negotiation_q_values_and_406(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    url = f"/objects/{buck['id']}"
    assert client.get(url).headers["content-type"] == "application/json"
    prefer_turtle = "application/json;q=0.5, text/turtle;q=0.9"
    assert (
        client.get(url, headers={"Accept": prefer_turtle})
        .headers["content-type"]
        .startswith("text/turtle")
    )
    refused = client.get(url, headers={"Accept": "image/png"})
    assert refused.status_code == 406
    assert refused.headers["content-type"] == "application/problem+json"


def test_unknown_term_is_422_with_the_shacl_report(client, auth) -> None:  # type: ignore[no-untyped-def]
    record = buck_record() | {"patterns": ["zigzag-of-doom"]}
    response = client.post("/objects", headers=auth("curator"), json=record)
    assert response.status_code == 422
    body = response.json()
    assert body["shacl"], body
    assert any("zigzag-of-doom" in str(result) for result in body["shacl"])
    assert client.get("/objects").json()["total"] == 0


def test_dangling_reference_is_422(client, auth) -> None:  # type: ignore[no-untyped-def]
    response = client.post(
        "/objects",
        headers=auth("curator"),
        json=mould_record("00000000-0000-0000-0000-00000000dead"),
    )
    assert response.status_code == 422
    assert response.json()["shacl"]


def test_production_chain_kinds_are_checked(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    response = client.post("/objects", headers=auth("curator"), json=moulding_record(buck["id"]))
    assert response.status_code == 422
    assert "made from a mould" in response.json()["detail"]


def test_put_replaces_the_graph_and_patch_merges(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    url = f"/objects/{buck['id']}"
    changed = buck_record() | {"materials": ["softwood"]}
    response = client.put(url, headers=auth("curator") | {"If-Match": 'W/"1"'}, json=changed)
    assert response.status_code == 200 and response.json()["version"] == 2
    graph = stored_graph(client, buck["iri"])
    assert graph is not None
    assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["softwood"]) in graph
    assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["hardwood"]) not in graph
    stale = client.put(url, headers=auth("curator") | {"If-Match": 'W/"1"'}, json=changed)
    assert stale.status_code == 412
    patched = client.patch(
        url,
        headers=auth("curator") | {"Content-Type": "application/merge-patch+json"},
        content=b'{"storage_location": null, "title": "Carved buck"}',
    )
    assert patched.status_code == 200, patched.text
    record = patched.json()["record"]
    assert record["title"] == "Carved buck" and "storage_location" not in record
    bad = client.patch(url, headers=auth("curator"), json={"materials": ["unobtainium"]})
    assert bad.status_code == 422
    assert client.get(url).json()["version"] == 3


def test_delete_refuses_while_used_then_removes_the_graph(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    assert client.delete(f"/objects/{mould['id']}", headers=auth("curator")).status_code == 409
    assert client.delete(f"/objects/{moulding['id']}", headers=auth("curator")).status_code == 204
    assert client.get(f"/objects/{moulding['id']}").status_code == 404
    assert stored_graph(client, moulding["iri"]) is None
    assert stored_graph(client, mould["iri"]) is not None


def test_duplicate_accession_is_409(client, auth) -> None:  # type: ignore[no-untyped-def]
    create(client, auth, buck_record("SAME-1"))
    again = client.post("/objects", headers=auth("curator"), json=buck_record("SAME-1"))
    assert again.status_code == 409


def test_store_down_mid_request_then_replayed(client, auth, settings) -> None:  # type: ignore[no-untyped-def]
    buck = create(client, auth, buck_record())
    sync = client.app.state.graph_sync  # type: ignore[attr-defined]
    live = sync.store
    sync.store = TripleStore.for_oxigraph("http://127.0.0.1:9")  # nothing listens there
    try:
        response = client.put(
            f"/objects/{buck['id']}",
            headers=auth("curator"),
            json=buck_record() | {"materials": ["softwood"]},
        )
        assert response.status_code == 200
        assert response.json()["rdf_synced"] is False
        # the database has the change, the store still has the old graph: the outbox knows
        graph = live.get_graph(buck["iri"])
        assert graph is not None
        assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["hardwood"]) in graph
        assert sync.replay() == 1  # still down: still pending
    finally:
        sync.store.close()
        sync.store = live
    assert sync.replay() == 0
    graph = live.get_graph(buck["iri"])
    assert graph is not None
    assert (URIRef(buck["iri"]), CRM["P45_consists_of"], HER["softwood"]) in graph


def test_rdf_rebuild_regenerates_every_graph(client, auth, stack) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    store = make_triple_store(stack.settings)
    store.update("DROP SILENT ALL")
    assert store.get_graph(moulding["iri"]) is None
    result = subprocess.run(
        [sys.executable, "-m", "service.cli", "rdf", "rebuild"],
        env=stack.child_env(),
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr
    assert "rebuilt 3 graphs" in result.stdout
    for obj in (buck, mould, moulding):
        assert store.get_graph(obj["iri"]) is not None
    store.close()


def test_scans_link_to_objects_as_digitisations(client, auth, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = meshes.write_ply(tmp_path / "buck.ply", *meshes.box_mesh())
    with open(path, "rb") as f:
        scan = client.post(
            "/scans", headers=auth("curator"), files={"file": ("buck.ply", f)}
        ).json()
    record = buck_record() | {"scans": [{"scan": scan["id"], "device": "Breuckmann smartSCAN"}]}
    buck = create(client, auth, record)
    graph = stored_graph(client, buck["iri"])
    assert graph is not None
    scan_iri = URIRef(f"{client.app.state.settings.base_iri}scans/{scan['id']}")  # type: ignore[attr-defined]
    digitization = graph.value(predicate=CRMDIG["L20_has_created"], object=scan_iri)
    assert (digitization, CRMDIG["L1_digitized"], URIRef(buck["iri"])) in graph
    turtle = client.get(f"/scans/{scan['id']}", headers={"Accept": "text/turtle"})
    scan_graph = Graph().parse(data=turtle.content, format="turtle")
    assert (scan_iri, None, CRMDIG["D9_Data_Object"]) in scan_graph
    assert client.delete(f"/scans/{scan['id']}", headers=auth("curator")).status_code == 409
    unknown = buck_record("GJS-B-002") | {"scans": [{"scan": "no-such-scan"}]}
    assert client.post("/objects", headers=auth("curator"), json=unknown).status_code == 422


def test_json_ld_is_compacted_with_the_published_context(client, auth) -> None:  # type: ignore[no-untyped-def]
    buck, mould, moulding = chain(client, auth)
    path = f"/objects/{moulding['id']}"
    answer = client.get(path, headers={"Accept": "application/ld+json"})
    assert answer.status_code == 200
    document = answer.json()
    base = client.app.state.settings.base_iri  # type: ignore[attr-defined]
    assert document["@context"] == f"{base}context.jsonld"
    text = answer.text
    assert '"classified_as"' in text and '"identified_by"' in text and '"_label"' in text
    # the published context, fetched as a client would, expands it to the Turtle's triples
    context = client.get("/context.jsonld")
    assert context.status_code == 200
    assert context.headers["content-type"].startswith("application/ld+json")
    document["@context"] = context.json()["@context"]
    expanded = Graph().parse(data=json.dumps(document), format="json-ld")
    turtle = Graph().parse(
        data=client.get(path, headers={"Accept": "text/turtle"}).text, format="turtle"
    )
    assert len(expanded) == len(turtle)
    assert isomorphic(expanded, turtle)
    # the expanded form, for a client that asks for it by profile
    profile = 'application/ld+json;profile="http://www.w3.org/ns/json-ld#expanded"'
    full = client.get(path, headers={"Accept": profile})
    assert full.status_code == 200 and "@context" not in full.text
