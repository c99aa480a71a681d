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


def test_evidence_is_kept_bounded_and_linked(client, auth) -> None:  # type: ignore[no-untyped-def]
    obj = create(client, auth, buck_record())
    evidence = {
        "votes": [{"term": "fret", "share": 0.75}, {"term": "dentil", "share": 0.25}],
        "neighbours": [{"scan_id": "s-1", "distance": 0.2, "terms": ["fret"]}],
        "method_version": "appearance 1",
    }
    made = _guess(client, auth, object_id=obj["id"], evidence=evidence)
    assert made.status_code == 201, made.text
    listed = {a["id"]: a for a in client.get("/assignments").json()}
    kept = listed[made.json()["id"]]["evidence"]
    assert kept == made.json()["evidence"]
    assert kept["votes"] == [v | {"confidence": None} for v in evidence["votes"]]
    assert kept["method_version"] == "appearance 1" and kept["calibration"] is None
    assert kept["neighbours"][0] | {"best_view": "", "scan": ""} == evidence["neighbours"][0] | {
        "best_view": "",
        "scan": "",
    }
    assert kept["neighbours"][0]["best_view"] == "/scans/s-1/views/best.png"
    # without evidence (a client's own guess) it is empty, not missing
    plain = _guess(client, auth, object_id=obj["id"], term="dentil").json()
    assert plain["evidence"] == {
        "votes": [],
        "neighbours": [],
        "method_version": None,
        "calibration": None,
    }
    # bounded: no unbounded list, no NaN distance, no share above 1
    too_many = {"votes": [{"term": f"t{i}", "share": 0.01} for i in range(33)]}
    for bad in (
        too_many,
        {"neighbours": [{"scan_id": "s", "distance": "NaN"}]},
        {"votes": [{"term": "fret", "share": 1.5}]},
    ):
        response = _guess(client, auth, object_id=obj["id"], evidence=bad)
        assert response.status_code == 422, bad
        assert response.headers["content-type"] == "application/problem+json"
    assert len(client.get("/assignments").json()) == 2  # nothing half-written


def test_evidence_of_a_crowded_vote_is_cut_to_its_bounds() -> None:
    """A record may carry more terms than the evidence keeps: the vote is cut, not refused
    (which would fail the whole enrichment)."""
    from types import SimpleNamespace

    import numpy as np

    from service.assignments.schemas import MAX_EVIDENCE_VOTES
    from service.similarity.service import SimilarityService
    from workers.geometry.retrieval import vote_labels

    labels = [[f"term-{i}-{j}" for j in range(20)] for i in range(5)]
    rows = [SimpleNamespace(scan_id=f"scan-{i}") for i in range(5)]
    distances = np.array([0.5, 0.1, np.inf, 0.3, 0.2])
    votes = vote_labels(labels, distances, k=5)
    assert len(votes) > MAX_EVIDENCE_VOTES
    evidence = SimilarityService._evidence(votes, votes, labels, rows, distances, "appearance")  # type: ignore[arg-type]
    assert len(evidence.votes) == MAX_EVIDENCE_VOTES
    assert [n.scan_id for n in evidence.neighbours] == ["scan-1", "scan-4", "scan-3", "scan-0"]
    assert all(len(n.terms) <= MAX_EVIDENCE_VOTES for n in evidence.neighbours)


def test_a_term_too_long_for_the_evidence_is_left_out_not_fatal() -> None:
    """Record slugs have no length bound of their own: a vote on one must not fail the
    enrichment (review of issue 17)."""
    from types import SimpleNamespace

    import numpy as np

    from service.assignments.schemas import MAX_EVIDENCE_TERM
    from service.similarity.service import SimilarityService
    from workers.geometry.retrieval import vote_labels

    long_term = "a" * (MAX_EVIDENCE_TERM + 1)
    labels = [[long_term, "fret"], ["fret"]]
    rows = [SimpleNamespace(scan_id="scan-0"), SimpleNamespace(scan_id="scan-1")]
    distances = np.array([0.1, 0.2])
    votes = vote_labels(labels, distances, k=5)
    evidence = SimilarityService._evidence(votes, votes, labels, rows, distances, "appearance")  # type: ignore[arg-type]
    assert [v.term for v in evidence.votes] == ["fret"]
    assert [n.terms for n in evidence.neighbours] == [["fret"], ["fret"]]
