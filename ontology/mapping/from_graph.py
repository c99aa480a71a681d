"""Graphs to records: reading a curator's record back from a graph :func:`record_to_graph`
wrote, or from a store holding many objects' graphs."""

from __future__ import annotations

import re
from collections.abc import Iterable

from rdflib import Graph, Literal, Node, URIRef

from ontology.mapping.iris import E22_HUMAN_MADE_OBJECT, P4_HAS_TIME_SPAN, _id_in, _root, object_iri
from ontology.mapping.rights import rights_of
from ontology.namespaces import CRM, CRMDIG, HER, RDF, RDFS, XSD
from ontology.records import (
    DateRange,
    Identifier,
    Maker,
    ObjectRecord,
    ScanLink,
)
from ontology.vocabulary import slug_of

_IDENTIFIER_FRAGMENT = re.compile(r"#identifier-(\d+)$")
# Graphs written before the bounds became xsd:dateTime carried the written form itself.
_PARTIAL_DATE_TYPES = (XSD.gYear, XSD.gYearMonth, XSD.date)


def _literal_text(graph: Graph, subject: Node, predicate: URIRef) -> str | None:
    values = sorted(str(o) for o in graph.objects(subject, predicate) if isinstance(o, Literal))
    if len(values) > 1:
        raise ValueError(f"{subject} has {len(values)} values of {predicate}, expected one")
    return values[0] if values else None


def _one(graph: Graph, subject: Node, predicate: URIRef) -> Node | None:
    values = sorted(graph.objects(subject, predicate), key=str)
    if len(values) > 1:
        raise ValueError(f"{subject} has {len(values)} values of {predicate}, expected one")
    return values[0] if values else None


def _concept_slug(iri: Node, what: str) -> str:
    slug = slug_of(iri) if isinstance(iri, URIRef) else None
    if slug is None:
        raise ValueError(f"{what} {iri} is not a concept of the project vocabulary")
    return slug


def _concept_slugs(values: Iterable[Node], what: str) -> list[str]:
    return sorted({_concept_slug(value, what) for value in values})


def _label(graph: Graph, node: Node, what: str) -> str:
    label = _literal_text(graph, node, RDFS.label)
    if label is None:
        raise ValueError(f"{what} {node} has no rdfs:label")
    return label


def _written_bound(graph: Graph, span: Node, written: URIRef, bound: URIRef) -> str | None:
    """A bound as the record wrote it: its qualifier; else the bound itself when it is a
    partial date (an older graph), or the day of an instant."""
    text = _literal_text(graph, span, written)
    if text is not None:
        return text
    value = _one(graph, span, bound)
    if not isinstance(value, Literal):
        return None
    if value.datatype in _PARTIAL_DATE_TYPES:
        return str(value)
    return str(value)[:10] if value.datatype == XSD.dateTime else None


def _time_span_bounds(graph: Graph, owner: Node) -> tuple[str | None, str | None]:
    span = _one(graph, owner, P4_HAS_TIME_SPAN)
    if span is None:
        return None, None
    return (
        _written_bound(graph, span, CRM.P79_beginning_is_qualified_by, CRM.P82a_begin_of_the_begin),
        _written_bound(graph, span, CRM.P80_end_is_qualified_by, CRM.P82b_end_of_the_end),
    )


def _items_of_role(graph: Graph, obj: URIRef, role: URIRef) -> list[Node]:
    items = graph.objects(obj, CRM.P65_shows_visual_item)
    return sorted((item for item in items if (item, RDF.type, role) in graph), key=str)


def _depicted_slugs(
    graph: Graph, obj: URIRef, role: URIRef, style: URIRef | None, what: str
) -> list[str]:
    """Slugs of the pattern (or motif) items; each also carries the style, which is set aside."""
    slugs = set()
    for item in _items_of_role(graph, obj, role):
        types = set(graph.objects(item, CRM.P2_has_type))
        own = types - {style} if style is not None else types
        if not own and style in types:
            own = {style}  # the item's concept is the style's own slug
        if len(own) != 1:
            raise ValueError(f"{what} {item} has {len(own)} concepts besides the style")
        slugs.add(_concept_slug(own.pop(), what))
    return sorted(slugs)


def _single_type_slug(graph: Graph, obj: URIRef, role: URIRef, what: str) -> str | None:
    items = _items_of_role(graph, obj, role)
    if not items:
        return None
    if len(items) > 1:
        raise ValueError(f"{obj} shows {len(items)} {what} items, expected one")
    concept_iri = _one(graph, items[0], CRM.P2_has_type)
    if concept_iri is None:
        raise ValueError(f"{what} {items[0]} has no crm:P2_has_type")
    return _concept_slug(concept_iri, what)


def _identifier_order(node: Node) -> tuple[bool, int, str]:
    # Written order first (#identifier-0, -1, ... -10); identifiers added by others after.
    match = _IDENTIFIER_FRAGMENT.search(str(node))
    return (match is None, int(match.group(1)) if match else 0, str(node))


def _agent(graph: Graph, activity: Node, what: str) -> Maker | None:
    agent = _one(graph, activity, CRM.P14_carried_out_by)
    if agent is None:
        return None
    is_person = (agent, RDF.type, CRM.E21_Person) in graph
    return Maker(name=_label(graph, agent, what), kind="person" if is_person else "group")


def graph_to_record(graph: Graph, *, base: str, object_id: str) -> ObjectRecord:
    """Read a record back from a graph :func:`record_to_graph` wrote (or a store holding it).

    Parameters
    ----------
    graph : rdflib.Graph
        Holds at least the object's own graph; other objects' triples are ignored.
    base : str
        The base IRI the graph was written with.
    object_id : str
        The object to read.

    Returns
    -------
    ObjectRecord
        Equal to the record the graph was written from.

    Raises
    ------
    ValueError
        If the graph does not describe the object the way :func:`record_to_graph` does.
    """
    obj = object_iri(base, object_id)
    if (obj, RDF.type, E22_HUMAN_MADE_OBJECT) not in graph:
        raise ValueError(f"the graph does not describe {obj} as a crm:E22_Human-Made_Object")
    root = _root(base)

    kinds = _concept_slugs(graph.objects(obj, CRM.P2_has_type), "object type")
    if len(kinds) != 1:
        raise ValueError(f"{obj} has {len(kinds)} object types (crm:P2_has_type), expected one")

    title_node = _one(graph, obj, CRM.P102_has_title)
    title = (
        _literal_text(graph, title_node, CRM.P190_has_symbolic_content)
        if title_node is not None
        else None
    ) or _literal_text(graph, obj, RDFS.label)
    if title is None:
        raise ValueError(f"{obj} has no title")

    identifiers = []
    for node in sorted(graph.objects(obj, CRM.P1_is_identified_by), key=_identifier_order):
        value = _literal_text(graph, node, CRM.P190_has_symbolic_content)
        if value is None:
            raise ValueError(f"identifier {node} has no crm:P190_has_symbolic_content")
        type_node = _one(graph, node, CRM.P2_has_type)
        if isinstance(type_node, URIRef) and slug_of(type_node) is None:  # a curator's E55
            name = _literal_text(graph, type_node, RDFS.label)
            identifiers.append(Identifier(value=value, type=name or str(type_node)))
        elif isinstance(type_node, URIRef):
            identifiers.append(Identifier(value=value, type=_concept_slug(type_node, "type")))
        elif type_node is not None:  # written by an older release
            identifiers.append(Identifier(value=value, type=str(type_node)))
        else:
            identifiers.append(Identifier(value=value))

    mark = _one(graph, obj, CRM.P128_carries)
    historical_marks = (
        _literal_text(graph, mark, CRM.P190_has_symbolic_content) if mark is not None else None
    )

    maker = designer = production_date = made_from = None
    techniques: list[str] = []
    production = _one_production(graph, obj)
    if production is not None:
        maker = _agent(graph, production, "maker")
        design = _one(graph, production, CRM.P9_consists_of)
        if design is not None:
            designer = _agent(graph, design, "designer")
        begin, end = _time_span_bounds(graph, production)
        if begin is not None or end is not None:
            production_date = DateRange(begin=begin, end=end)
        source = _one(graph, production, CRM.P16_used_specific_object)
        if source is not None:
            made_from = _id_in(source, f"{root}objects/", "an object")
        techniques = _concept_slugs(
            graph.objects(production, CRM.P32_used_general_technique), "technique"
        )

    storage = _one(graph, obj, CRM.P55_has_current_location)
    style_slug = _single_type_slug(graph, obj, HER.StyleVisualItem, "style")
    style = HER[style_slug] if style_slug else None

    return ObjectRecord(
        kind=kinds[0],
        title=title,
        identifiers=identifiers,
        description=_literal_text(graph, obj, CRM.P3_has_note),
        historical_marks=historical_marks,
        maker=maker,
        designer=designer,
        production_date=production_date,
        techniques=techniques,
        materials=_concept_slugs(graph.objects(obj, CRM.P45_consists_of), "material"),
        style=style_slug,
        patterns=_depicted_slugs(graph, obj, HER.PatternVisualItem, style, "pattern"),
        motifs=_depicted_slugs(graph, obj, HER.MotifVisualItem, style, "motif"),
        cross_section=_single_type_slug(graph, obj, HER.CrossSectionVisualItem, "cross-section"),
        storage_location=_label(graph, storage, "place") if storage is not None else None,
        installation_locations=sorted(
            _label(graph, place, "place") for place in graph.objects(obj, HER.installedAt)
        ),
        made_from=made_from,
        scans=_scan_links(graph, obj, root),
        rights=rights_of(graph, obj),
    )


def _one_production(graph: Graph, obj: URIRef) -> Node | None:
    candidates = graph.subjects(CRM.P108_has_produced, obj)
    productions = sorted(
        (p for p in candidates if (p, RDF.type, CRM.E12_Production) in graph), key=str
    )
    if len(productions) > 1:
        raise ValueError(f"{obj} has {len(productions)} productions, expected at most one")
    return productions[0] if productions else None


def _scan_links(graph: Graph, obj: URIRef, root: str) -> list[ScanLink]:
    links = []
    for digitization in graph.subjects(CRMDIG.L1_digitized, obj):
        if (digitization, RDF.type, CRMDIG.D2_Digitization_Process) not in graph:
            continue
        scan = _one(graph, digitization, CRMDIG.L20_has_created)
        if scan is None:
            raise ValueError(f"digitization {digitization} created no data object")
        device = _one(graph, digitization, CRMDIG.L12_happened_on_device)
        begin, _ = _time_span_bounds(graph, digitization)
        links.append(
            ScanLink(
                scan=_id_in(scan, f"{root}scans/", "a scan"),
                device=_label(graph, device, "device") if device is not None else None,
                date=begin,
            )
        )
    return sorted(links, key=lambda link: link.scan)
