"""The CRMdig graphs of what the service does with digital objects: an uploaded scan
(``D9_Data_Object``), a job's formal derivation (``D3``) and an automatic classification
(``E13_Attribute_Assignment``, a ``D10_Software_Execution``)."""

from __future__ import annotations

import re
from datetime import datetime
from decimal import Decimal
from typing import Literal as TypingLiteral

from rdflib import Graph, Literal, URIRef

from ontology.mapping.iris import (
    E22_HUMAN_MADE_OBJECT,
    SOFTWARE_NAME,
    _part,
    assignment_iri,
    derivation_iri,
    scan_iri,
    software_iri,
)
from ontology.mapping.rights import add_rights
from ontology.mapping.to_graph import _add_named, _add_time_span
from ontology.namespaces import CRM, CRMDIG, HER, RDF, XSD, bind_all
from ontology.records import Rights

ReviewStatus = TypingLiteral["pending", "accepted", "rejected"]
REVIEW_STATUSES: tuple[str, ...] = ("pending", "accepted", "rejected")

#: What a guess of each facet proposes: a visual item of this role, the shape a curated
#: statement of the record has (``obj P65_shows_visual_item item``, ``item P2_has_type term``).
FACET_ROLES: dict[str, URIRef] = {
    "patterns": HER.PatternVisualItem,
    "motifs": HER.MotifVisualItem,
    "style": HER.StyleVisualItem,
}

_SHA256 = re.compile(r"^[0-9a-fA-F]{64}$")


def _aware(when: datetime, what: str) -> Literal:
    if when.tzinfo is None or when.utcoffset() is None:
        raise ValueError(f"{what} must be timezone-aware, e.g. datetime.now(UTC)")
    return Literal(when.isoformat(), datatype=XSD.dateTime)


def _add_software(graph: Graph, base: str, version: str) -> URIRef:
    software = _add_named(graph, software_iri(base, version), CRMDIG.D14_Software, SOFTWARE_NAME)
    graph.add((software, HER.softwareVersion, Literal(version)))
    return software


def scan_graph(
    *,
    base: str,
    scan_id: str,
    filename: str,
    sha256: str,
    media_type: str,
    size_bytes: int,
    rights: Rights | None = None,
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
    rights : Rights, optional
        The scan's licence, holder and credit line (`ontology.mapping.rights`).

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
    if rights is not None:
        add_rights(graph, scan, rights, base)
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
