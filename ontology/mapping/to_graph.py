"""Records to graphs: the CIDOC CRM 7.1 triples of one curator's record (title, identifiers,
production with its time-span, maker and designer, places, style, patterns and motifs,
digitizations), and the node builders the other graph writers share."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol
from urllib.parse import quote

from rdflib import Graph, Literal, Node, URIRef

from ontology.mapping.iris import (
    E22_HUMAN_MADE_OBJECT,
    E52_TIME_SPAN,
    P4_HAS_TIME_SPAN,
    _part,
    agent_iri,
    device_iri,
    identifier_type_iri,
    object_iri,
    place_iri,
    scan_iri,
)
from ontology.mapping.rights import add_rights
from ontology.namespaces import CRM, CRMDIG, HER, RDF, RDFS, XSD, bind_all
from ontology.records import (
    Maker,
    ObjectRecord,
    ScanLink,
    earliest_day,
    latest_day,
)
from ontology.vocabulary import concept, related

Triple = tuple[Node, Node, Node]


class TripleSink(Protocol):
    """Where the builders put triples: an rdflib graph, or a plain list (`_TripleList`)."""

    def add(self, triple: Triple, /) -> object: ...


class _TripleList(list[Triple]):
    def add(self, triple: Triple, /) -> None:
        self.append(triple)


def _begin_instant(value: str) -> Literal:
    """The first instant a partial date ("1800", "1800-05", "1800-05-17") can mean, in UTC
    (a bound with a zone compares with every other; rdflib writes it as +00:00)."""
    return Literal(f"{earliest_day(value).isoformat()}T00:00:00+00:00", datatype=XSD.dateTime)


def _end_instant(value: str) -> Literal:
    """The last instant a partial date can mean ("1840" ends 1840-12-31T23:59:59+00:00)."""
    return Literal(f"{latest_day(value).isoformat()}T23:59:59+00:00", datatype=XSD.dateTime)


def _add_time_span(
    graph: TripleSink, owner: URIRef, span: URIRef, begin: Literal | None, end: Literal | None
) -> None:
    graph.add((owner, P4_HAS_TIME_SPAN, span))
    graph.add((span, RDF.type, E52_TIME_SPAN))
    if begin is not None:
        graph.add((span, CRM.P82a_begin_of_the_begin, begin))
    if end is not None:
        graph.add((span, CRM.P82b_end_of_the_end, end))


def _add_dated_span(
    graph: TripleSink, owner: URIRef, span: URIRef, begin: str | None, end: str | None
) -> None:
    """A time-span of partial dates: xsd:dateTime bounds (CRM and Linked Art practice: they
    compare as instants whatever the precision), and the dates as written, which say how
    precisely the bounds are known (P79/P80, "beginning/end is qualified by")."""
    _add_time_span(
        graph,
        owner,
        span,
        _begin_instant(begin) if begin else None,
        _end_instant(end) if end else None,
    )
    if begin:
        graph.add((span, CRM.P79_beginning_is_qualified_by, Literal(begin)))
    if end:
        graph.add((span, CRM.P80_end_is_qualified_by, Literal(end)))


def _add_named(graph: TripleSink, node: URIRef, node_type: URIRef, name: str) -> URIRef:
    graph.add((node, RDF.type, node_type))
    graph.add((node, RDFS.label, Literal(name)))
    return node


def _add_visual_item(
    graph: TripleSink, obj: URIRef, item: URIRef, role: URIRef, types: Iterable[URIRef]
) -> None:
    graph.add((obj, CRM.P65_shows_visual_item, item))
    graph.add((item, RDF.type, CRM.E36_Visual_Item))
    graph.add((item, RDF.type, role))
    for concept_iri in types:
        graph.add((item, CRM.P2_has_type, concept_iri))


def _identifier_type(graph: TripleSink, type_name: str, base: str) -> URIRef:
    """A known identifier type is a concept of the vocabulary; any other a curator wrote is
    an ``E55_Type`` of its own, named by the text (P2's range is E55, never a literal)."""
    known = concept(type_name, "identifier-types")
    if known is not None:
        return known
    return _add_named(graph, identifier_type_iri(base, type_name), CRM.E55_Type, type_name)


def record_to_graph(record: ObjectRecord, *, base: str, object_id: str) -> Graph:
    """The CIDOC CRM 7.1 graph of one curator's record.

    Parameters
    ----------
    record : ObjectRecord
        The record, already checked by pydantic.
    base : str
        The service's base IRI.
    object_id : str
        The object's id, which fixes its IRI (:func:`object_iri`).

    Returns
    -------
    rdflib.Graph
        The object (``E22_Human-Made_Object``) and the nodes that describe it only; shared
        places, agents, devices and referenced objects appear with just their type and label.
        Check it with :func:`ontology.validation.validate`.
    """
    graph = bind_all(Graph())
    for triple in record_to_triples(record, base=base, object_id=object_id):
        graph.add(triple)
    return graph


def record_to_triples(record: ObjectRecord, *, base: str, object_id: str) -> list[Triple]:
    """The triples of :func:`record_to_graph` as a list, for writing many records at once:
    an rdflib graph's indexes cost more than the mapping itself."""
    graph = _TripleList()
    obj = object_iri(base, object_id)
    graph.add((obj, RDF.type, E22_HUMAN_MADE_OBJECT))
    graph.add((obj, CRM.P2_has_type, HER[record.kind]))
    graph.add((obj, RDFS.label, Literal(record.title)))

    title = _part(obj, "title")
    graph.add((obj, CRM.P102_has_title, title))
    graph.add((title, RDF.type, CRM.E35_Title))
    graph.add((title, CRM.P190_has_symbolic_content, Literal(record.title)))

    for index, identifier in enumerate(record.identifiers):
        node = _part(obj, f"identifier-{index}")
        graph.add((obj, CRM.P1_is_identified_by, node))
        graph.add((node, RDF.type, CRM.E42_Identifier))
        graph.add((node, CRM.P190_has_symbolic_content, Literal(identifier.value)))
        graph.add((node, CRM.P2_has_type, _identifier_type(graph, identifier.type, base)))

    if record.description is not None:
        graph.add((obj, CRM.P3_has_note, Literal(record.description)))
    if record.historical_marks is not None:
        mark = _part(obj, "mark")
        graph.add((obj, CRM.P128_carries, mark))
        graph.add((mark, RDF.type, CRM.E37_Mark))
        graph.add((mark, CRM.P190_has_symbolic_content, Literal(record.historical_marks)))

    if (
        record.maker
        or record.designer
        or record.production_date
        or record.techniques
        or record.made_from
    ):
        _add_production(graph, obj, record, base)

    for material in record.materials:
        graph.add((obj, CRM.P45_consists_of, HER[material]))
    if record.storage_location is not None:
        place = _add_named(
            graph, place_iri(base, record.storage_location), CRM.E53_Place, record.storage_location
        )
        graph.add((obj, CRM.P55_has_current_location, place))
    for location in record.installation_locations:
        place = _add_named(graph, place_iri(base, location), CRM.E53_Place, location)
        graph.add((obj, HER.installedAt, place))

    style = [HER[record.style]] if record.style else []
    if style:
        _add_visual_item(graph, obj, _part(obj, "style"), HER.StyleVisualItem, style)
    for pattern in record.patterns:
        item = _part(obj, f"pattern-{pattern}")
        _add_visual_item(graph, obj, item, HER.PatternVisualItem, [HER[pattern], *style])
        # a pattern is composed of its motifs (seed 001 §4): those of the record it relates to
        for motif in sorted(set(record.motifs) & related(pattern)):
            graph.add((item, CRM.P106_is_composed_of, _part(obj, f"motif-{motif}")))
    for motif in record.motifs:
        item = _part(obj, f"motif-{motif}")
        _add_visual_item(graph, obj, item, HER.MotifVisualItem, [HER[motif], *style])
    if record.cross_section:
        item = _part(obj, "cross-section")
        _add_visual_item(graph, obj, item, HER.CrossSectionVisualItem, [HER[record.cross_section]])

    for link in record.scans:
        _add_digitization(graph, obj, link, base)
    if record.rights is not None:
        add_rights(graph, obj, record.rights, base)
    return graph


def _add_production(graph: TripleSink, obj: URIRef, record: ObjectRecord, base: str) -> None:
    production = _part(obj, "production")
    graph.add((production, RDF.type, CRM.E12_Production))
    graph.add((production, CRM.P108_has_produced, obj))
    if record.made_from is not None:
        graph.add((production, CRM.P16_used_specific_object, object_iri(base, record.made_from)))
    if record.production_date is not None:
        dates = record.production_date
        _add_dated_span(graph, production, _part(obj, "time-span"), dates.begin, dates.end)
    if record.maker is not None:
        graph.add((production, CRM.P14_carried_out_by, _add_agent(graph, record.maker, base)))
    if record.designer is not None:
        # the designer carried out a part of the production, the design, not the making
        design = _part(obj, "design")
        graph.add((production, CRM.P9_consists_of, design))
        graph.add((design, RDF.type, CRM.E7_Activity))
        graph.add((design, RDF.type, HER.DesignActivity))
        graph.add((design, CRM.P14_carried_out_by, _add_agent(graph, record.designer, base)))
    for technique in record.techniques:
        graph.add((production, CRM.P32_used_general_technique, HER[technique]))


def _add_agent(graph: TripleSink, agent: Maker, base: str) -> URIRef:
    agent_type = CRM.E21_Person if agent.kind == "person" else CRM.E74_Group
    return _add_named(graph, agent_iri(base, agent.name), agent_type, agent.name)


def _add_digitization(graph: TripleSink, obj: URIRef, link: ScanLink, base: str) -> None:
    fragment = f"digitization-{quote(link.scan, safe='')}"
    digitization = _part(obj, fragment)
    scan = scan_iri(base, link.scan)
    graph.add((digitization, RDF.type, CRMDIG.D2_Digitization_Process))
    graph.add((digitization, CRMDIG.L1_digitized, obj))
    graph.add((digitization, CRMDIG.L20_has_created, scan))
    graph.add((scan, RDF.type, CRMDIG.D9_Data_Object))
    if link.device is not None:
        device = _add_named(
            graph, device_iri(base, link.device), CRMDIG.D8_Digital_Device, link.device
        )
        graph.add((digitization, CRMDIG.L12_happened_on_device, device))
    if link.date is not None:
        # A day (or month, or year) the scan was made in: it began and ended within it.
        span = _part(obj, f"{fragment}-time-span")
        _add_dated_span(graph, digitization, span, link.date, link.date)
