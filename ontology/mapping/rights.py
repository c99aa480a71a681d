"""Rights in CIDOC CRM 7.1: what an object or a file is subject to and who holds it.

``<thing> P104_is_subject_to <thing#right>``, an ``E30_Right`` typed (P2) by the licence or
rights statement IRI (rightsstatements.org, Creative Commons), with the credit line as its
note (P3); ``<thing> P105_right_held_by <agent>``, the holder as an ``E74_Group`` of the
shared agents. Both the object (``E22``, an ``E72 Legal Object``) and a scan (``D9``, an
``E73`` and so an ``E72``) are in P104's and P105's domain.
"""

from __future__ import annotations

from typing import Protocol

from rdflib import Graph, Literal, Node, URIRef

from ontology.mapping.iris import _part, agent_iri
from ontology.namespaces import CRM, RDF, RDFS
from ontology.records import Rights

__all__ = ["add_rights", "rights_of"]


class _Sink(Protocol):
    """An rdflib graph or `to_graph`'s triple list."""

    def add(self, triple: tuple[Node, Node, Node], /) -> object: ...


def add_rights(graph: _Sink, subject: URIRef, rights: Rights, base: str) -> None:
    right = _part(subject, "right")
    licence = URIRef(rights.licence)
    graph.add((subject, CRM.P104_is_subject_to, right))
    graph.add((right, RDF.type, CRM.E30_Right))
    graph.add((right, CRM.P2_has_type, licence))
    graph.add((licence, RDF.type, CRM.E55_Type))
    if rights.credit_line is not None:
        graph.add((right, CRM.P3_has_note, Literal(rights.credit_line)))
    if rights.holder is not None:
        holder = agent_iri(base, rights.holder)
        graph.add((holder, RDF.type, CRM.E74_Group))
        graph.add((holder, RDFS.label, Literal(rights.holder)))
        graph.add((subject, CRM.P105_right_held_by, holder))


def rights_of(graph: Graph, subject: URIRef) -> Rights | None:
    """The rights `add_rights` wrote for ``subject``; None when it has none."""
    right = graph.value(subject, CRM.P104_is_subject_to)
    if right is None:
        return None
    licence = graph.value(right, CRM.P2_has_type)
    if licence is None:
        raise ValueError(f"the right of {subject} names no licence (P2_has_type)")
    credit = graph.value(right, CRM.P3_has_note)
    holder = graph.value(subject, CRM.P105_right_held_by)
    holder_name = graph.value(holder, RDFS.label) if holder is not None else None
    return Rights(
        licence=str(licence),
        holder=str(holder_name) if holder_name is not None else None,
        credit_line=str(credit) if credit is not None else None,
    )
