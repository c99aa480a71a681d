"""Records to CIDOC CRM 7.1 / CRMdig graphs and back, as pure functions.

Every IRI is minted from the service's base IRI (``base``, e.g. ``"http://127.0.0.1:8000/"``):

* objects ``{base}objects/{id}``, scans ``{base}scans/{id}``, job output files
  ``{base}jobs/{job_id}/files/{name}``, the software ``{base}software/heritage-repository/
  {version}``, automatic assignments ``{base}assignments/{id}``;
* the parts of one object's description are hash IRIs of the object (``#production``,
  ``#time-span``, ``#title``, ``#identifier-0``, ``#mark``, ``#style``,
  ``#pattern-egg-and-dart``, ``#motif-egg``, ``#cross-section``, ``#digitization-{scan}``),
  so a record's graph can be replaced as a whole;
* places, agents and devices are shared between records: ``{base}places/{slug}``,
  ``{base}agents/{slug}``, ``{base}devices/{slug}``, the slug made from the name (so names
  that differ only in case or punctuation name the same thing).

Concepts are ``HER[slug]`` whether or not the vocabulary has them: the SHACL shapes, not
this module, report an unknown slug.
"""

from __future__ import annotations

import hashlib
import re
import unicodedata
from collections.abc import Iterable
from datetime import datetime
from decimal import Decimal
from typing import Literal as TypingLiteral
from typing import Protocol
from urllib.parse import quote, unquote, urlsplit

from rdflib import Graph, Literal, Node, URIRef

from ontology.namespaces import CRM, CRMDIG, HER, RDF, RDFS, XSD, bind_all
from ontology.records import (
    DateRange,
    Identifier,
    Maker,
    ObjectRecord,
    ScanLink,
    earliest_day,
    latest_day,
)
from ontology.vocabulary import concept, related, slug_of

__all__ = [
    "SOFTWARE_NAME",
    "agent_iri",
    "assignment_iri",
    "attribute_assignment_graph",
    "derivation_graph",
    "derivation_iri",
    "device_iri",
    "file_iri",
    "graph_to_record",
    "name_slug",
    "object_iri",
    "place_iri",
    "record_to_graph",
    "scan_graph",
    "scan_iri",
    "software_iri",
]

SOFTWARE_NAME = "heritage-repository"
ReviewStatus = TypingLiteral["pending", "accepted", "rejected"]
REVIEW_STATUSES: tuple[str, ...] = ("pending", "accepted", "rejected")

#: What a guess of each facet proposes: a visual item of this role, the shape a curated
#: statement of the record has (``obj P65_shows_visual_item item``, ``item P2_has_type term``).
FACET_ROLES: dict[str, URIRef] = {
    "patterns": HER.PatternVisualItem,
    "motifs": HER.MotifVisualItem,
    "style": HER.StyleVisualItem,
}

# CRM 7.1 local names that are not Python identifiers, spelt once.
E22_HUMAN_MADE_OBJECT = CRM["E22_Human-Made_Object"]
E52_TIME_SPAN = CRM["E52_Time-Span"]
P4_HAS_TIME_SPAN = CRM["P4_has_time-span"]

_SHA256 = re.compile(r"^[0-9a-fA-F]{64}$")
_IDENTIFIER_FRAGMENT = re.compile(r"#identifier-(\d+)$")
# Graphs written before the bounds became xsd:dateTime carried the written form itself.
_PARTIAL_DATE_TYPES = (XSD.gYear, XSD.gYearMonth, XSD.date)


# --- IRIs --------------------------------------------------------------------------------------


def _root(base: str) -> str:
    parts = urlsplit(base)
    if not parts.scheme or not parts.netloc:
        raise ValueError(f"base must be an absolute IRI such as 'http://host/', not {base!r}")
    return base if base.endswith("/") else base + "/"


def _segment(value: str, what: str) -> str:
    if not value or not value.strip():
        raise ValueError(f"{what} must not be empty")
    return quote(value, safe="")


def object_iri(base: str, object_id: str) -> URIRef:
    """The IRI of a collection object: ``{base}objects/{object_id}``.

    Parameters
    ----------
    base : str
        The service's base IRI.
    object_id : str
        The object's id; percent-encoded into one path segment.

    Returns
    -------
    rdflib.URIRef
    """
    return URIRef(f"{_root(base)}objects/{_segment(object_id, 'object id')}")


def scan_iri(base: str, scan_id: str) -> URIRef:
    """The IRI of an uploaded scan (a ``D9_Data_Object``): ``{base}scans/{scan_id}``."""
    return URIRef(f"{_root(base)}scans/{_segment(scan_id, 'scan id')}")


def file_iri(base: str, job_id: str, name: str) -> URIRef:
    """The IRI of a file a job wrote: ``{base}jobs/{job_id}/files/{name}``."""
    return URIRef(
        f"{_root(base)}jobs/{_segment(job_id, 'job id')}/files/{_segment(name, 'file name')}"
    )


def software_iri(base: str, version: str) -> URIRef:
    """The IRI of one release of this software: ``{base}software/heritage-repository/{version}``."""
    return URIRef(f"{_root(base)}software/{SOFTWARE_NAME}/{_segment(version, 'version')}")


def derivation_iri(base: str, job_id: str) -> URIRef:
    """The IRI of the formal derivation a job performed: ``{base}jobs/{job_id}#derivation``."""
    return URIRef(f"{_root(base)}jobs/{_segment(job_id, 'job id')}#derivation")


def assignment_iri(base: str, assignment_id: str) -> URIRef:
    """The IRI of an automatic attribute assignment: ``{base}assignments/{assignment_id}``."""
    return URIRef(f"{_root(base)}assignments/{_segment(assignment_id, 'assignment id')}")


def name_slug(name: str) -> str:
    """A stable IRI slug for a name: ``"Store B, bay 4"`` -> ``"store-b-bay-4"``.

    Parameters
    ----------
    name : str
        A place, agent or device name.

    Returns
    -------
    str
        Lower-case ASCII letters and digits joined by hyphens; a name with none of those
        (say, in a non-Latin script) gets ``"name-"`` and a hash of the name instead.
    """
    ascii_name = unicodedata.normalize("NFKD", name).encode("ascii", "ignore").decode()
    slug = re.sub(r"[^a-z0-9]+", "-", ascii_name.lower()).strip("-")
    if slug:
        return slug
    return "name-" + hashlib.sha256(name.encode()).hexdigest()[:16]


def place_iri(base: str, name: str) -> URIRef:
    """The IRI of a named place: ``{base}places/{slug of name}``."""
    return URIRef(f"{_root(base)}places/{name_slug(name)}")


def agent_iri(base: str, name: str) -> URIRef:
    """The IRI of a named person or group: ``{base}agents/{slug of name}``."""
    return URIRef(f"{_root(base)}agents/{name_slug(name)}")


def device_iri(base: str, name: str) -> URIRef:
    """The IRI of a named digital device: ``{base}devices/{slug of name}``."""
    return URIRef(f"{_root(base)}devices/{name_slug(name)}")


Triple = tuple[Node, Node, Node]


class TripleSink(Protocol):
    """Where the builders put triples: an rdflib graph, or a plain list (`_TripleList`)."""

    def add(self, triple: Triple, /) -> object: ...


class _TripleList(list[Triple]):
    def add(self, triple: Triple, /) -> None:
        self.append(triple)


def _part(owner: URIRef, fragment: str) -> URIRef:
    """A node that belongs to ``owner``: its IRI with a fragment. An owner that is itself a
    fragment (``jobs/{id}#derivation``) extends it (``#derivation-time-span``): an IRI has at
    most one ``#`` (RFC 3987), and the store refuses a second."""
    if "#" in owner:
        return URIRef(f"{owner}-{fragment}")
    return URIRef(f"{owner}#{fragment}")


def _id_in(iri: Node, prefix: str, what: str) -> str:
    text = str(iri)
    if not isinstance(iri, URIRef) or not text.startswith(prefix) or "/" in text[len(prefix) :]:
        raise ValueError(f"{text} is not the IRI of {what} under {prefix}")
    return unquote(text[len(prefix) :])


# --- records to graphs ---------------------------------------------------------------------------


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


def identifier_type_iri(base: str, name: str) -> URIRef:
    """The IRI of an identifier type a curator named outside the vocabulary:
    ``{base}identifier-types/{slug of name}``."""
    return URIRef(f"{_root(base)}identifier-types/{name_slug(name)}")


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


# --- graphs to records ---------------------------------------------------------------------------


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


# --- scans, derivations and automatic assignments -------------------------------------------------


def _aware(when: datetime, what: str) -> Literal:
    if when.tzinfo is None or when.utcoffset() is None:
        raise ValueError(f"{what} must be timezone-aware, e.g. datetime.now(UTC)")
    return Literal(when.isoformat(), datatype=XSD.dateTime)


def _add_software(graph: Graph, base: str, version: str) -> URIRef:
    software = _add_named(graph, software_iri(base, version), CRMDIG.D14_Software, SOFTWARE_NAME)
    graph.add((software, HER.softwareVersion, Literal(version)))
    return software


def scan_graph(
    *, base: str, scan_id: str, filename: str, sha256: str, media_type: str, size_bytes: int
) -> Graph:
    """The graph of one uploaded scan file: a CRMdig ``D9_Data_Object``.

    Parameters
    ----------
    base : str
        The service's base IRI.
    scan_id : str
        The scan's id (:func:`scan_iri`).
    filename : str
        The name it was uploaded with; also its ``rdfs:label``.
    sha256 : str
        Hex SHA-256 of the file's bytes (stored lower-case).
    media_type : str
        What kind of file it is (``her:mediaType``), e.g. ``model/stl`` or ``ply``.
    size_bytes : int
        The file's length (``her:byteSize``).

    Returns
    -------
    rdflib.Graph
        The data object with two ``E42_Identifier`` nodes, typed ``her:sha256`` and
        ``her:filename``.
    """
    if not _SHA256.fullmatch(sha256):
        raise ValueError(f"sha256 must be 64 hexadecimal digits, not {sha256!r}")
    if not filename or not media_type:
        raise ValueError("filename and media_type must not be empty")
    if size_bytes < 0:
        raise ValueError(f"size_bytes must be >= 0, not {size_bytes}")
    graph = bind_all(Graph())
    scan = scan_iri(base, scan_id)
    _add_named(graph, scan, CRMDIG.D9_Data_Object, filename)
    for type_slug, value in (("sha256", sha256.lower()), ("filename", filename)):
        node = _part(scan, type_slug)
        graph.add((scan, CRM.P1_is_identified_by, node))
        graph.add((node, RDF.type, CRM.E42_Identifier))
        graph.add((node, CRM.P190_has_symbolic_content, Literal(value)))
        graph.add((node, CRM.P2_has_type, HER[type_slug]))
    graph.add((scan, HER.mediaType, Literal(media_type)))
    graph.add((scan, HER.byteSize, Literal(size_bytes, datatype=XSD.nonNegativeInteger)))
    return graph


def derivation_graph(
    *,
    base: str,
    source: URIRef,
    derivative: URIRef,
    job_id: str,
    kind: str,
    software_version: str,
    label: str,
    when: datetime | None = None,
) -> Graph:
    """The graph of a job deriving a data object from another: a CRMdig ``D3_Formal_Derivation``.

    A job that writes several files is one derivation with several derivatives: call this
    once per file and add the graphs together.

    Parameters
    ----------
    base : str
        The service's base IRI.
    source : rdflib.URIRef
        What the job read (``L21_used_as_derivation_source``), usually a scan.
    derivative : rdflib.URIRef
        What it wrote (``L22_created_derivative``), usually a :func:`file_iri`.
    job_id : str
        The job, which fixes the derivation's IRI (:func:`derivation_iri`).
    kind : str
        The job's kind, e.g. ``"saliency"`` (``her:derivationKind``).
    software_version : str
        The release of this software that ran it (``L23_used_software_or_firmware``).
    label : str
        A human-readable name for the derivative, e.g. ``"saliency: saliency.npy"``.
    when : datetime.datetime, optional
        When it ran (timezone-aware); recorded as the derivation's time-span.

    Returns
    -------
    rdflib.Graph
    """
    if not kind or not label:
        raise ValueError("kind and label must not be empty")
    graph = bind_all(Graph())
    derivation = derivation_iri(base, job_id)
    _add_named(graph, derivation, CRMDIG.D3_Formal_Derivation, f"{kind} (job {job_id})")
    graph.add((derivation, HER.derivationKind, Literal(kind)))
    graph.add((derivation, CRMDIG.L21_used_as_derivation_source, source))
    graph.add((derivation, CRMDIG.L22_created_derivative, derivative))
    _add_named(graph, derivative, CRMDIG.D9_Data_Object, label)
    software = _add_software(graph, base, software_version)
    graph.add((derivation, CRMDIG.L23_used_software_or_firmware, software))
    if when is not None:
        instant = _aware(when, "when")
        _add_time_span(graph, derivation, _part(derivation, "time-span"), instant, instant)
    return graph


def attribute_assignment_graph(
    *,
    base: str,
    assignment_id: str,
    target: URIRef,
    target_is_object: bool,
    facet: str,
    term: URIRef,
    confidence: float,
    method: str,
    software_version: str,
    when: datetime,
    neighbours: list[URIRef],
    status: ReviewStatus,
) -> Graph:
    """The graph of an automatic classification: a CRM ``E13_Attribute_Assignment``.

    A guess has the shape of the statement it would become: it assigns (``P141_assigned``) a
    visual item of the facet's role typed with the term, by ``P65_shows_visual_item`` for an
    object, just as the curated record says ``object P65 item . item P2_has_type term``. A scan
    is a ``D9_Data_Object``, outside P65's domain (E24): a guess about a scan alone says the
    scan refers to the item (``P67_refers_to``). The software is a tool, not an actor, in CRM
    (``P14_carried_out_by`` ranges over ``E39_Actor``), so the assignment is also a CRMdig
    ``D10_Software_Execution`` that ``L23_used_software_or_firmware`` the software.

    Parameters
    ----------
    base : str
        The service's base IRI.
    assignment_id : str
        Fixes the IRI (:func:`assignment_iri`).
    target : rdflib.URIRef
        What was classified (``P140_assigned_attribute_to``), an object or a scan.
    target_is_object : bool
        True for an object (an ``E22_Human-Made_Object``), False for a scan (a ``D9``).
    facet : {"patterns", "motifs", "style", "kind"}
        Which kind of visual item is guessed (:data:`FACET_ROLES`); ``"kind"`` guesses the
        object type itself (``P2_has_type``, assigning the concept).
    term : rdflib.URIRef
        The concept, e.g. ``HER["regency"]``.
    confidence : float
        In [0, 1] (``her:confidence``, an ``xsd:decimal``).
    method : str
        Name of the method (``her:method``).
    software_version : str
        Release of this software that made it.
    when : datetime.datetime
        When it was made; timezone-aware.
    neighbours : list of rdflib.URIRef
        Already-described objects or scans the method relied on (``her:usedNeighbour``).
    status : {"pending", "accepted", "rejected"}
        Where a curator's review stands (``her:reviewStatus``).

    Returns
    -------
    rdflib.Graph
    """
    if facet not in (*FACET_ROLES, "kind"):
        raise ValueError(f"facet must be one of {', '.join(FACET_ROLES)}, kind, not {facet!r}")
    in_range = isinstance(confidence, int | float) and 0.0 <= confidence <= 1.0
    if isinstance(confidence, bool) or not in_range:
        raise ValueError(f"confidence must be a number in [0, 1], not {confidence!r}")
    if status not in REVIEW_STATUSES:
        raise ValueError(f"status must be one of {', '.join(REVIEW_STATUSES)}, not {status!r}")
    if not method:
        raise ValueError("method must not be empty")
    instant = _aware(when, "when")
    graph = bind_all(Graph())
    assignment = assignment_iri(base, assignment_id)
    graph.add((assignment, RDF.type, CRM.E13_Attribute_Assignment))
    graph.add((assignment, RDF.type, CRMDIG.D10_Software_Execution))
    graph.add((assignment, CRM.P140_assigned_attribute_to, target))
    # the target's class, so that the graph alone shows the property fits its domain
    graph.add(
        (target, RDF.type, E22_HUMAN_MADE_OBJECT if target_is_object else CRMDIG.D9_Data_Object)
    )
    if facet == "kind":  # the record says `object P2_has_type kind`: so does the guess
        graph.add((assignment, CRM.P141_assigned, term))
        property_type = CRM.P2_has_type if target_is_object else CRM.P67_refers_to
    else:
        item = _part(assignment, "visual-item")
        graph.add((item, RDF.type, CRM.E36_Visual_Item))
        graph.add((item, RDF.type, FACET_ROLES[facet]))
        graph.add((item, CRM.P2_has_type, term))
        graph.add((assignment, CRM.P141_assigned, item))
        property_type = CRM.P65_shows_visual_item if target_is_object else CRM.P67_refers_to
    graph.add((assignment, CRM.P177_assigned_property_of_type, property_type))
    software = _add_software(graph, base, software_version)
    graph.add((assignment, CRMDIG.L23_used_software_or_firmware, software))
    _add_time_span(graph, assignment, _part(assignment, "time-span"), instant, instant)
    # repr() keeps the float's shortest round-tripping digits (0.1, not 0.1000000000000000055).
    graph.add((assignment, HER.confidence, Literal(Decimal(repr(float(confidence))))))
    graph.add((assignment, HER.method, Literal(method)))
    for neighbour in neighbours:
        graph.add((assignment, HER.usedNeighbour, neighbour))
    graph.add((assignment, HER.reviewStatus, Literal(status)))
    return graph
