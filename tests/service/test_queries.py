"""The example queries in ontology/queries/, run through /sparql against a seeded collection."""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import pytest
from rdflib import URIRef

from ontology.mapping import attribute_assignment_graph, scan_iri
from ontology.namespaces import HER
from tests.service.test_objects import buck_record, create, mould_record, moulding_record
from tests.support import meshes

QUERIES = Path(__file__).resolve().parents[2] / "ontology" / "queries"


def select(client, name: str) -> list[dict[str, str]]:  # type: ignore[no-untyped-def]
    query = (QUERIES / name).read_text()
    response = client.post(
        "/sparql", data={"query": query}, headers={"Accept": "application/sparql-results+json"}
    )
    assert response.status_code == 200, response.text
    return [
        {k: v["value"] for k, v in row.items()} for row in response.json()["results"]["bindings"]
    ]


@pytest.fixture
def collection(client, auth, tmp_path):  # type: ignore[no-untyped-def]
    """Two chains and some odd ones out; one scan with two machine guesses."""
    buck = create(client, auth, buck_record("GJS-B-001"))
    mould = create(client, auth, mould_record(buck["id"], "GJS-M-001"))
    moulding = create(client, auth, moulding_record(mould["id"], "GJS-C-001"))
    other = moulding_record(mould["id"], "GJS-C-002") | {
        "patterns": ["bead-and-reel"],
        "motifs": ["bead", "reel"],
        "materials": ["composition-plaster"],
        "production_date": {"begin": "1845"},
    }
    late = create(client, auth, other)
    foreign = moulding_record(mould["id"], "XX-C-003") | {
        "maker": {"name": "Another Firm"},
        "title": "Egg and dart by another firm",
    }
    create(client, auth, foreign)
    # a narrower kind (a cornice is a moulding), two identifiers, and only a begin date
    cornice = moulding_record(mould["id"], "GJS-K-001") | {
        "kind": "cornice",
        "title": "Egg and dart cornice, hall",
        "identifiers": [{"value": "GJS-K-001"}, {"value": "J/12", "type": "old stock number"}],
        "production_date": {"begin": "1815"},
    }
    cornice = create(client, auth, cornice)
    path = meshes.write_ply(tmp_path / "unlabelled.ply", *meshes.box_mesh(2))
    with open(path, "rb") as f:
        scan = client.post("/scans", headers=auth("curator"), files={"file": ("u.ply", f)}).json()
    state = client.app.state
    base = state.settings.base_iri
    for n, (pattern, confidence, status) in enumerate(
        [("fret", 0.91, "pending"), ("dentil", 0.55, "pending"), ("guilloche", 0.95, "accepted")]
    ):
        graph = attribute_assignment_graph(
            base=base,
            assignment_id=f"test-{n}",
            target=scan_iri(base, scan["id"]),
            target_is_object=False,
            facet="patterns",
            term=HER[pattern],
            confidence=confidence,
            method="siftflow-knn",
            software_version="0.1.0",
            when=datetime.now(UTC),
            neighbours=[],
            status=status,
        )
        for dataset in state.sparql_datasets.values():  # guesses about a public scan
            dataset.put_graph(
                f"{base}assignments/test-{n}", graph.serialize(format="nt", encoding="utf-8")
            )
    return {
        "buck": buck,
        "mould": mould,
        "moulding": moulding,
        "late": late,
        "cornice": cornice,
        "scan": scan,
    }


def test_every_query_has_a_sentence(collection) -> None:  # type: ignore[no-untyped-def]
    for path in QUERIES.glob("*.rq"):
        assert path.read_text().startswith("# "), path.name


def test_egg_and_dart_mouldings(client, collection) -> None:  # type: ignore[no-untyped-def]
    rows = select(client, "egg_and_dart_mouldings.rq")
    # the cornice is a moulding too; one row per object, with its accession number only
    assert [r["accession"] for r in rows] == ["GJS-C-001", "GJS-K-001", "XX-C-003"]


def test_regency_by_jackson_between_1800_and_1840(client, collection) -> None:  # type: ignore[no-untyped-def]
    rows = select(client, "regency_by_jackson_1800_1840.rq")
    # the cornice has a begin (1815) and no end: an open-ended date is kept, 1845 is not
    assert [r["object"] for r in rows] == [
        collection["cornice"]["iri"],
        collection["moulding"]["iri"],
    ]
    assert "end" not in rows[0]
    # bounds are instants (compared as such, not as text); the year as written qualifies it
    assert datetime.fromisoformat(rows[0]["begin"]) == datetime(1815, 1, 1, tzinfo=UTC)
    assert rows[0]["written_begin"] == "1815"


def test_production_chain(client, collection) -> None:  # type: ignore[no-untyped-def]
    rows = select(client, "production_chain.rq")
    assert rows == [
        {
            "moulding": collection["moulding"]["iri"],
            "mould": collection["mould"]["iri"],
            "buck": collection["buck"]["iri"],
        }
    ]


def test_inferred_patterns_to_review(client, collection) -> None:  # type: ignore[no-untyped-def]
    rows = select(client, "inferred_patterns_to_review.rq")
    base = client.app.state.settings.base_iri
    assert rows == [
        {
            "scan": str(scan_iri(base, collection["scan"]["id"])),
            "pattern": str(HER["fret"]),
            "confidence": "0.91",
        }
    ]


def test_objects_per_pattern_and_material(client, collection) -> None:  # type: ignore[no-untyped-def]
    rows = select(client, "objects_per_pattern_and_material.rq")
    counts = {(URIRef(r["pattern"]), URIRef(r["material"])): int(r["objects"]) for r in rows}
    assert counts == {
        (HER["bead-and-reel"], HER["composition-plaster"]): 1,
        (HER["egg-and-dart"], HER["plaster"]): 3,  # the moulding, the cornice, the foreign one
    }
