"""Records to CIDOC CRM 7.1 graphs and back; scans, derivations and assignments."""

from __future__ import annotations

from datetime import UTC, datetime
from decimal import Decimal

import pytest
from rdflib import Graph, Literal, URIRef

from ontology.mapping import (
    attribute_assignment_graph,
    derivation_graph,
    file_iri,
    graph_to_record,
    name_slug,
    object_iri,
    record_to_graph,
    scan_graph,
    scan_iri,
    software_iri,
)
from ontology.namespaces import CRM, CRMDIG, CRMDIG_FORTH, HER, OWL, RDF, RDFS, XSD
from ontology.records import DateRange, ObjectRecord
from ontology.validation import validate
from ontology.vocabulary import load_crmdig_alignment
from tests.ontology.factories import BASE, MINIMAL, full_record, minimal_record, varied_record

WHEN = datetime(2024, 3, 1, 12, 0, tzinfo=UTC)
E22 = CRM["E22_Human-Made_Object"]


def round_trip(record: ObjectRecord, object_id: str = "o1") -> ObjectRecord:
    return graph_to_record(
        record_to_graph(record, base=BASE, object_id=object_id), base=BASE, object_id=object_id
    )


def all_graphs() -> Graph:
    graph = record_to_graph(full_record(), base=BASE, object_id="o1")
    graph += scan_graph(
        base=BASE,
        scan_id="scan-1",
        filename="cornice.ply",
        sha256="ab" * 32,
        media_type="model/ply",
        size_bytes=1024,
    )
    graph += derivation_graph(
        base=BASE,
        source=scan_iri(BASE, "scan-1"),
        derivative=file_iri(BASE, "j1", "saliency.npy"),
        job_id="j1",
        kind="saliency",
        software_version="0.1.0",
        label="saliency: saliency.npy",
        when=WHEN,
    )
    graph += assignment()
    return graph


def assignment(**overrides: object) -> Graph:
    arguments: dict[str, object] = dict(
        base=BASE,
        assignment_id="a1",
        target=object_iri(BASE, "o1"),
        target_is_object=True,
        facet="style",
        term=HER["regency"],
        confidence=0.82,
        method="saliency-retrieval",
        software_version="0.1.0",
        when=WHEN,
        neighbours=[object_iri(BASE, "o2"), object_iri(BASE, "o3")],
        status="pending",
    )
    return attribute_assignment_graph(**(arguments | overrides))  # type: ignore[arg-type]


# --- IRIs ------------------------------------------------------------------------------------


def test_iris_follow_the_contract() -> None:
    assert object_iri(BASE, "42") == URIRef("http://127.0.0.1:8000/objects/42")
    assert scan_iri(BASE, "s1") == URIRef("http://127.0.0.1:8000/scans/s1")
    assert file_iri(BASE, "j1", "mesh.ply") == URIRef(
        "http://127.0.0.1:8000/jobs/j1/files/mesh.ply"
    )
    assert software_iri(BASE, "0.1.0") == URIRef(
        "http://127.0.0.1:8000/software/heritage-repository/0.1.0"
    )
    # Ids are one path segment; a base without its slash gets one.
    assert object_iri("http://h/api", "a/b c") == URIRef("http://h/api/objects/a%2Fb%20c")


def test_iris_refuse_bad_input() -> None:
    with pytest.raises(ValueError, match="absolute IRI"):
        object_iri("objects", "1")
    with pytest.raises(ValueError, match="object id must not be empty"):
        object_iri(BASE, " ")


def test_name_slugs_are_stable() -> None:
    assert name_slug("Store B, bay 4") == "store-b-bay-4"
    assert name_slug("Zürich") == "zurich"
    assert name_slug("東京") == name_slug("東京") != name_slug("大阪")
    assert name_slug("東京").startswith("name-")


def test_object_parts_are_hash_iris_and_shared_things_have_slug_iris() -> None:
    graph = record_to_graph(full_record(), base=BASE, object_id="o1")
    obj = "http://127.0.0.1:8000/objects/o1"
    subjects = {str(s) for s in graph.subjects()}
    for fragment in (
        "production",
        "time-span",
        "title",
        "identifier-0",
        "identifier-2",
        "mark",
        "style",
        "pattern-egg-and-dart",
        "motif-egg",
        "cross-section",
        "digitization-scan-1",
        "digitization-scan-2",
        "digitization-scan-2-time-span",
    ):
        assert f"{obj}#{fragment}" in subjects, fragment
    assert (URIRef(f"{BASE}places/store-b-bay-4"), RDFS.label, Literal("Store B, bay 4")) in graph
    assert (URIRef(f"{BASE}agents/george-jackson-and-sons"), RDF.type, CRM.E74_Group) in graph
    assert (
        URIRef(f"{BASE}devices/breuckmann-smartscan"),
        RDF.type,
        CRMDIG.D8_Digital_Device,
    ) in graph


# --- the CRM model ---------------------------------------------------------------------------


def test_full_record_is_modelled_in_crm() -> None:
    graph = record_to_graph(full_record(), base=BASE, object_id="o1")
    obj = object_iri(BASE, "o1")
    production = URIRef(f"{obj}#production")
    span = URIRef(f"{obj}#time-span")
    expected = [
        (obj, RDF.type, E22),
        (obj, CRM.P2_has_type, HER["moulding"]),
        (obj, RDFS.label, Literal("Egg and dart cornice, drawing room")),
        (
            URIRef(f"{obj}#title"),
            CRM.P190_has_symbolic_content,
            Literal("Egg and dart cornice, drawing room"),
        ),
        (URIRef(f"{obj}#identifier-0"), CRM.P2_has_type, HER["accession"]),
        (
            URIRef(f"{obj}#identifier-1"),
            CRM.P2_has_type,
            URIRef(f"{BASE}identifier-types/old-stock-number"),
        ),
        (obj, CRM.P3_has_note, Literal("A run of cornice.")),
        (obj, CRM.P128_carries, URIRef(f"{obj}#mark")),
        (URIRef(f"{obj}#mark"), RDF.type, CRM.E37_Mark),
        (production, RDF.type, CRM.E12_Production),
        (production, CRM.P108_has_produced, obj),
        (production, CRM.P16_used_specific_object, object_iri(BASE, "mould-1")),
        (production, CRM["P4_has_time-span"], span),
        (span, RDF.type, CRM["E52_Time-Span"]),
        # instants that compare across precisions, and the dates as the record wrote them
        (span, CRM.P82a_begin_of_the_begin, Literal("1820-05-01T00:00:00Z", datatype=XSD.dateTime)),
        (span, CRM.P79_beginning_is_qualified_by, Literal("1820-05-01")),
        (span, CRM.P82b_end_of_the_end, Literal("1821-12-31T23:59:59Z", datatype=XSD.dateTime)),
        (span, CRM.P80_end_is_qualified_by, Literal("1821")),
        (production, CRM.P32_used_general_technique, HER["running"]),
        (obj, CRM.P45_consists_of, HER["composition-plaster"]),
        (obj, CRM.P55_has_current_location, URIRef(f"{BASE}places/store-b-bay-4")),
        (obj, HER.installedAt, URIRef(f"{BASE}places/regency-town-house-hove")),
        (URIRef(f"{obj}#pattern-egg-and-dart"), RDF.type, CRM.E36_Visual_Item),
        (URIRef(f"{obj}#pattern-egg-and-dart"), CRM.P2_has_type, HER["egg-and-dart"]),
        (URIRef(f"{obj}#pattern-egg-and-dart"), CRM.P2_has_type, HER["regency"]),
        (URIRef(f"{obj}#motif-dart"), CRM.P2_has_type, HER["regency"]),
        (URIRef(f"{obj}#cross-section"), CRM.P2_has_type, HER["ovolo"]),
        (URIRef(f"{obj}#digitization-scan-2"), CRMDIG.L1_digitized, obj),
        (URIRef(f"{obj}#digitization-scan-2"), CRMDIG.L20_has_created, scan_iri(BASE, "scan-2")),
        (scan_iri(BASE, "scan-2"), RDF.type, CRMDIG.D9_Data_Object),
    ]
    missing = [triple for triple in expected if triple not in graph]
    assert not missing
    # The cross-section is not a pattern or motif, so it does not carry the style.
    assert (URIRef(f"{obj}#cross-section"), CRM.P2_has_type, HER["regency"]) not in graph


def test_a_person_maker_is_an_e21_person() -> None:
    record = ObjectRecord.model_validate(
        MINIMAL | {"maker": {"name": "A. Carver", "kind": "person"}}
    )
    graph = record_to_graph(record, base=BASE, object_id="o1")
    assert (URIRef(f"{BASE}agents/a-carver"), RDF.type, CRM.E21_Person) in graph


def test_graphs_use_crm_7_1_names_only() -> None:
    graph = all_graphs()
    terms = {str(t) for triple in graph for t in triple if isinstance(t, URIRef)}
    crm_terms = {t.removeprefix(str(CRM)) for t in terms if t.startswith(str(CRM))}
    # CRM 5/6 names the original model used, replaced in 7.1 by E22 and E74.
    for old in ("E84", "E40", "E24", "E19", "Man-Made", "Information_Carrier", "Legal_Body"):
        assert not [t for t in crm_terms if old in t], old
    assert "E22_Human-Made_Object" in crm_terms and "E74_Group" in crm_terms
    assert not [t for t in terms if t.startswith(str(CRMDIG_FORTH))]


def test_every_crmdig_term_written_is_aligned_with_forth() -> None:
    graph = all_graphs()
    used = {
        t for triple in graph for t in triple if isinstance(t, URIRef) and t.startswith(str(CRMDIG))
    }
    alignment = load_crmdig_alignment()
    for term in used:
        forth = CRMDIG_FORTH[term.removeprefix(str(CRMDIG))]
        assert (term, OWL.equivalentClass, forth) in alignment or (
            term,
            OWL.equivalentProperty,
            forth,
        ) in alignment, term


# --- round trips -------------------------------------------------------------------------------


def test_full_record_round_trips() -> None:
    record = full_record()
    assert round_trip(record) == record


@pytest.mark.parametrize(
    "rights",
    [
        {"licence": "https://creativecommons.org/licenses/by-nc/4.0/", "holder": "A museum",
         "credit_line": "Courtesy of a museum"},
        {"licence": "http://rightsstatements.org/vocab/InC/1.0/"},
        {"licence": "https://creativecommons.org/publicdomain/zero/1.0/",
         "credit_line": "No rights reserved"},
    ],
)  # fmt: skip
def test_rights_are_an_e30_right_with_its_holder_and_round_trip(rights: dict[str, str]) -> None:
    record = ObjectRecord.model_validate(MINIMAL | {"rights": rights})
    graph = record_to_graph(record, base=BASE, object_id="o1")
    obj = URIRef(f"{BASE}objects/o1")
    (right,) = graph.objects(obj, CRM.P104_is_subject_to)
    assert (right, RDF.type, CRM.E30_Right) in graph
    assert (right, CRM.P2_has_type, URIRef(rights["licence"])) in graph
    holders = [str(graph.value(h, RDFS.label)) for h in graph.objects(obj, CRM.P105_right_held_by)]
    assert holders == ([rights["holder"]] if "holder" in rights else [])
    assert validate(graph).conforms
    assert round_trip(record) == record


def test_access_settings_stay_out_of_the_graph() -> None:
    """Who may see a record is not a fact about the object: the graph is the same, and the
    store's datasets decide who reads it (service.graphs.build)."""
    closed = ObjectRecord.model_validate(
        MINIMAL | {"visibility": "private", "field_visibility": {"description": "private"}}
    )
    opened = ObjectRecord.model_validate(MINIMAL)
    assert set(record_to_graph(closed, base=BASE, object_id="o1")) == set(
        record_to_graph(opened, base=BASE, object_id="o1")
    )


def test_a_graph_written_before_the_bounds_were_instants_still_reads() -> None:
    """Graphs in a store not yet rebuilt carry xsd:gYear/gYearMonth/date bounds and no
    qualifiers: they read as the same record (`heritage rdf rebuild` then rewrites them)."""
    record = full_record()
    graph = record_to_graph(record, base=BASE, object_id="o1")
    span = URIRef(f"{BASE}objects/o1#time-span")
    for written, bound in [
        (CRM.P79_beginning_is_qualified_by, CRM.P82a_begin_of_the_begin),
        (CRM.P80_end_is_qualified_by, CRM.P82b_end_of_the_end),
    ]:
        text = str(graph.value(span, written))
        graph.remove((span, written, None))
        graph.set((span, bound, Literal(text, datatype={4: XSD.gYear, 10: XSD.date}[len(text)])))
    assert graph.value(span, CRM.P82b_end_of_the_end) == Literal("1821", datatype=XSD.gYear)
    assert graph_to_record(graph, base=BASE, object_id="o1") == record


def test_a_month_ends_on_its_last_day() -> None:
    record = full_record().model_copy(
        update={"production_date": DateRange(begin="1820-02", end="1824-02")}
    )
    graph = record_to_graph(record, base=BASE, object_id="o1")
    span = URIRef(f"{BASE}objects/o1#time-span")
    assert str(graph.value(span, CRM.P82a_begin_of_the_begin)) == "1820-02-01T00:00:00+00:00"
    assert str(graph.value(span, CRM.P82b_end_of_the_end)) == "1824-02-29T23:59:59+00:00"  # leap
    assert round_trip(record) == record


def test_minimal_record_round_trips_without_a_production() -> None:
    record = minimal_record()
    graph = record_to_graph(record, base=BASE, object_id="o1")
    assert not list(graph.subjects(RDF.type, CRM.E12_Production))
    assert round_trip(record) == record


@pytest.mark.parametrize("seed", range(300))
def test_varied_records_round_trip(seed: int) -> None:
    record = varied_record(seed)
    assert round_trip(record, object_id=f"object {seed}/x") == record


def test_a_pattern_with_the_same_slug_as_the_style_round_trips() -> None:
    record = ObjectRecord.model_validate(
        MINIMAL | {"style": "regency", "patterns": ["regency", "fret"], "motifs": ["regency"]}
    )
    assert round_trip(record) == record


def test_records_read_back_from_a_store_holding_many() -> None:
    buck = minimal_record()
    mould = ObjectRecord.model_validate(
        MINIMAL
        | {
            "kind": "mould",
            "title": "Mould",
            "made_from": "buck",
            "techniques": ["casting"],
            "maker": {"name": "George Jackson and Sons"},
        }
    )
    cornice = full_record().model_copy(update={"made_from": "mould"})
    store = Graph()
    for object_id, record in (("buck", buck), ("mould", mould), ("cornice", cornice)):
        store += record_to_graph(record, base=BASE, object_id=object_id)
    assert graph_to_record(store, base=BASE, object_id="buck") == buck
    assert graph_to_record(store, base=BASE, object_id="mould") == mould
    assert graph_to_record(store, base=BASE, object_id="cornice") == cornice


def test_reading_an_object_the_graph_does_not_describe_fails() -> None:
    with pytest.raises(ValueError, match="does not describe"):
        graph_to_record(Graph(), base=BASE, object_id="o1")
    graph = record_to_graph(minimal_record(), base=BASE, object_id="o1")
    graph.remove((object_iri(BASE, "o1"), CRM.P2_has_type, None))
    with pytest.raises(ValueError, match="0 object types"):
        graph_to_record(graph, base=BASE, object_id="o1")


# --- scans, derivations, assignments -------------------------------------------------------------


def test_scan_graph() -> None:
    graph = scan_graph(
        base=BASE,
        scan_id="s1",
        filename="buck.ply",
        sha256="AB" * 32,
        media_type="model/ply",
        size_bytes=2048,
    )
    scan = scan_iri(BASE, "s1")
    assert (scan, RDF.type, CRMDIG.D9_Data_Object) in graph
    assert (scan, HER.mediaType, Literal("model/ply")) in graph
    assert (scan, HER.byteSize, Literal(2048, datatype=XSD.nonNegativeInteger)) in graph
    digest = URIRef(f"{scan}#sha256")
    assert (digest, CRM.P190_has_symbolic_content, Literal("ab" * 32)) in graph
    assert (digest, CRM.P2_has_type, HER["sha256"]) in graph
    assert (URIRef(f"{scan}#filename"), CRM.P190_has_symbolic_content, Literal("buck.ply")) in graph


def test_scan_graph_refuses_bad_input() -> None:
    arguments = dict(
        base=BASE, scan_id="s1", filename="a.ply", sha256="ab" * 32, media_type="ply", size_bytes=1
    )
    with pytest.raises(ValueError, match="64 hexadecimal"):
        scan_graph(**(arguments | {"sha256": "xyz"}))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="size_bytes"):
        scan_graph(**(arguments | {"size_bytes": -1}))  # type: ignore[arg-type]


def test_derivation_graph_one_job_several_files() -> None:
    graph = Graph()
    for name in ("saliency.npy", "preview.png"):
        graph += derivation_graph(
            base=BASE,
            source=scan_iri(BASE, "s1"),
            derivative=file_iri(BASE, "j1", name),
            job_id="j1",
            kind="saliency",
            software_version="0.1.0",
            label=f"saliency: {name}",
        )
    derivation = URIRef(f"{BASE}jobs/j1#derivation")
    software = software_iri(BASE, "0.1.0")
    assert (derivation, RDF.type, CRMDIG.D3_Formal_Derivation) in graph
    assert (derivation, CRMDIG.L21_used_as_derivation_source, scan_iri(BASE, "s1")) in graph
    assert len(set(graph.objects(derivation, CRMDIG.L22_created_derivative))) == 2
    assert len(set(graph.objects(derivation, RDFS.label))) == 1
    assert (file_iri(BASE, "j1", "preview.png"), RDF.type, CRMDIG.D9_Data_Object) in graph
    assert (derivation, CRMDIG.L23_used_software_or_firmware, software) in graph
    assert (software, RDFS.label, Literal("heritage-repository")) in graph
    assert (software, HER.softwareVersion, Literal("0.1.0")) in graph
    assert graph.value(derivation, CRM["P4_has_time-span"]) is None


def test_derivation_graph_with_a_time() -> None:
    graph = derivation_graph(
        base=BASE,
        source=scan_iri(BASE, "s1"),
        derivative=file_iri(BASE, "j1", "x"),
        job_id="j1",
        kind="saliency",
        software_version="0.1.0",
        label="x",
        when=WHEN,
    )
    span = graph.value(URIRef(f"{BASE}jobs/j1#derivation"), CRM["P4_has_time-span"])
    assert graph.value(span, CRM.P82a_begin_of_the_begin) == Literal(
        "2024-03-01T12:00:00+00:00", datatype=XSD.dateTime
    )


def test_attribute_assignment_graph() -> None:
    graph = assignment()
    node = URIRef(f"{BASE}assignments/a1")
    assert (node, RDF.type, CRM.E13_Attribute_Assignment) in graph
    assert (node, CRM.P140_assigned_attribute_to, object_iri(BASE, "o1")) in graph
    # the shape of the curated statement: object P65 item, item P2 term
    item = graph.value(node, CRM.P141_assigned)
    assert (item, RDF.type, CRM.E36_Visual_Item) in graph
    assert (item, RDF.type, HER.StyleVisualItem) in graph
    assert (item, CRM.P2_has_type, HER["regency"]) in graph
    assert (node, CRM.P177_assigned_property_of_type, CRM.P65_shows_visual_item) in graph
    assert (object_iri(BASE, "o1"), RDF.type, E22) in graph
    assert validate(graph).conforms, validate(graph).text
    assert (node, CRMDIG.L23_used_software_or_firmware, software_iri(BASE, "0.1.0")) in graph
    confidence = graph.value(node, HER.confidence)
    assert isinstance(confidence, Literal) and confidence.datatype == XSD.decimal
    assert confidence.value == Decimal("0.82")
    assert (node, HER.method, Literal("saliency-retrieval")) in graph
    assert set(graph.objects(node, HER.usedNeighbour)) == {
        object_iri(BASE, "o2"),
        object_iri(BASE, "o3"),
    }
    assert (node, HER.reviewStatus, Literal("pending")) in graph
    assert graph.value(node, CRM["P4_has_time-span"]) is not None


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"confidence": 1.5}, "confidence must be a number in"),
        ({"confidence": float("nan")}, "confidence must be a number in"),
        ({"status": "maybe"}, "status must be one of"),
        ({"when": datetime(2024, 3, 1)}, "timezone-aware"),
    ],
)
def test_attribute_assignment_refuses_bad_input(overrides: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        assignment(**overrides)


def test_a_guess_about_a_scan_refers_to_the_item() -> None:
    """A scan (D9) is outside P65's domain: its guess says the scan refers to the item."""
    graph = assignment(target=scan_iri(BASE, "s1"), target_is_object=False, facet="patterns",
                       term=HER["fret"])  # fmt: skip
    node = URIRef(f"{BASE}assignments/a1")
    assert (node, CRM.P177_assigned_property_of_type, CRM.P67_refers_to) in graph
    assert (scan_iri(BASE, "s1"), RDF.type, CRMDIG.D9_Data_Object) in graph
    item = graph.value(node, CRM.P141_assigned)
    assert (item, RDF.type, HER.PatternVisualItem) in graph
    assert validate(graph).conforms, validate(graph).text
    with pytest.raises(ValueError, match="facet"):
        assignment(facet="colour")


def test_a_pattern_is_composed_of_its_motifs() -> None:
    record = ObjectRecord.model_validate(
        MINIMAL | {"patterns": ["egg-and-dart"], "motifs": ["dart", "egg", "acanthus"]}
    )
    graph = record_to_graph(record, base=BASE, object_id="o1")
    obj = object_iri(BASE, "o1")
    pattern = URIRef(f"{obj}#pattern-egg-and-dart")
    parts = set(graph.objects(pattern, CRM.P106_is_composed_of))
    assert parts == {URIRef(f"{obj}#motif-egg"), URIRef(f"{obj}#motif-dart")}  # not acanthus
    assert validate(graph).conforms, validate(graph).text
    assert round_trip(record) == record


def test_an_identifier_type_outside_the_vocabulary_is_an_e55_type() -> None:
    record = ObjectRecord.model_validate(
        MINIMAL | {"identifiers": [{"value": "J/7", "type": "old stock number"}]}
    )
    graph = record_to_graph(record, base=BASE, object_id="o1")
    node = graph.value(object_iri(BASE, "o1"), CRM.P1_is_identified_by)
    kind = graph.value(node, CRM.P2_has_type)
    assert kind == URIRef(f"{BASE}identifier-types/old-stock-number")
    assert (kind, RDF.type, CRM.E55_Type) in graph
    assert (kind, RDFS.label, Literal("old stock number")) in graph
    assert validate(graph).conforms, validate(graph).text
    assert round_trip(record) == record


def test_the_designer_is_not_the_maker() -> None:
    """The designer carried out a part of the production (its design), not the making."""
    record = ObjectRecord.model_validate(
        MINIMAL
        | {
            "maker": {"name": "George Jackson and Sons"},
            "designer": {"name": "Robert Adam", "kind": "person"},
        }
    )
    graph = record_to_graph(record, base=BASE, object_id="o1")
    production = graph.value(predicate=CRM.P108_has_produced, object=object_iri(BASE, "o1"))
    design = graph.value(production, CRM.P9_consists_of)
    assert (design, RDF.type, HER.DesignActivity) in graph
    adam = graph.value(design, CRM.P14_carried_out_by)
    assert (adam, RDF.type, CRM.E21_Person) in graph
    assert graph.value(production, CRM.P14_carried_out_by) != adam
    assert validate(graph).conforms, validate(graph).text
    assert round_trip(record) == record
    designed_only = ObjectRecord.model_validate(MINIMAL | {"designer": {"name": "Robert Adam"}})
    assert round_trip(designed_only) == designed_only
