"""Machine guesses are E13 Attribute Assignments until a curator accepts or rejects them."""

from __future__ import annotations

from rdflib import RDF, URIRef

from ontology.namespaces import CRM, HER
from tests.service.test_objects import buck_record, create, stored_graph
from tests.support import meshes


def _guess(client, auth, **fields):  # type: ignore[no-untyped-def]
    body = {"facet": "patterns", "term": "fret", "confidence": 0.9, "method": "siftflow-knn"}
    return client.post("/assignments", headers=auth("researcher"), json=body | fields)


def test_a_guess_is_never_stated_as_fact(client, auth) -> None:  # type: ignore[no-untyped-def]
    obj = create(client, auth, buck_record())
    response = _guess(client, auth, object_id=obj["id"], neighbours=[])
    assert response.status_code == 201, response.text
    guess = response.json()
    assert guess["status"] == "pending"
    graph = stored_graph(client, guess["iri"])
    assert graph is not None
    me = URIRef(guess["iri"])
    assert (me, CRM["P140_assigned_attribute_to"], URIRef(obj["iri"])) in graph
    # the shape of the curated statement it would become: object P65 item, item P2 fret
    assert (me, CRM["P177_assigned_property_of_type"], CRM["P65_shows_visual_item"]) in graph
    item = graph.value(me, CRM["P141_assigned"])
    assert (item, CRM["P2_has_type"], HER["fret"]) in graph
    assert (item, RDF.type, HER["PatternVisualItem"]) in graph
    record_graph = stored_graph(client, obj["iri"])
    assert record_graph is not None
    assert (None, CRM["P2_has_type"], HER["fret"]) not in record_graph  # not a curated fact
    pending = client.get("/assignments", params={"status": "pending"}).json()
    assert [a["id"] for a in pending] == [guess["id"]]


def test_accepting_makes_it_a_curated_statement(client, auth) -> None:  # type: ignore[no-untyped-def]
    obj = create(client, auth, buck_record())
    guess = _guess(client, auth, object_id=obj["id"], facet="style", term="regency").json()
    assert (
        client.post(f"/assignments/{guess['id']}/accept", headers=auth("researcher")).status_code
        == 403
    )
    accepted = client.post(f"/assignments/{guess['id']}/accept", headers=auth("curator"))
    assert accepted.status_code == 200 and accepted.json()["status"] == "accepted"
    record = client.get(f"/objects/{obj['id']}").json()
    assert record["record"]["style"] == "regency" and record["version"] == 2
    again = client.post(f"/assignments/{guess['id']}/reject", headers=auth("curator"))
    assert again.status_code == 409


def test_rejecting_leaves_the_record_alone(client, auth) -> None:  # type: ignore[no-untyped-def]
    obj = create(client, auth, buck_record())
    guess = _guess(client, auth, object_id=obj["id"]).json()
    rejected = client.post(f"/assignments/{guess['id']}/reject", headers=auth("curator"))
    assert rejected.status_code == 200 and rejected.json()["status"] == "rejected"
    assert client.get(f"/objects/{obj['id']}").json()["version"] == 1


def test_guesses_about_scans_and_bad_guesses(client, auth, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = meshes.write_ply(tmp_path / "u.ply", *meshes.box_mesh(3))
    with open(path, "rb") as f:
        scan = client.post("/scans", headers=auth("curator"), files={"file": ("u.ply", f)}).json()
    guess = _guess(client, auth, scan_id=scan["id"]).json()
    # not linked to an object record yet: it cannot become a curated statement
    assert (
        client.post(f"/assignments/{guess['id']}/accept", headers=auth("curator")).status_code
        == 409
    )
    assert _guess(client, auth, scan_id=scan["id"], term="zigzag").status_code == 422
    assert _guess(client, auth, scan_id=scan["id"], confidence=1.5).status_code == 422
    assert _guess(client, auth).status_code == 422  # no target
    assert _guess(client, auth, scan_id="no-such-scan").status_code == 422
