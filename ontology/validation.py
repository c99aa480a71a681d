"""Check graphs against the project's SHACL shapes (``shapes.ttl``) with pyshacl."""

from __future__ import annotations

from functools import cache
from typing import NamedTuple

from pyshacl import validate as shacl_validate
from rdflib import BNode, Graph, Literal, Node, URIRef

from ontology.namespaces import HER, RDF, RDFS, SH, SKOS, bind_all
from ontology.vocabulary import load_turtle, load_vocabulary, slug_of

__all__ = ["ValidationReport", "load_shapes", "validate"]

ValidationResult = dict[str, str | None]


class ValidationReport(NamedTuple):
    """The outcome of :func:`validate`.

    Attributes
    ----------
    conforms : bool
        True when no shape reported a violation.
    results : list of dict
        One per problem, JSON-serialisable: ``focus_node``, ``path``, ``value`` (each a
        string or None), ``message`` (names the offending value), ``severity``
        (``"Violation"``, ``"Warning"`` or ``"Info"``) and ``source_shape``. Sorted.
    text : str
        A readable summary, one line per result.
    """

    conforms: bool
    results: list[ValidationResult]
    text: str


@cache
def load_shapes() -> Graph:
    """The SHACL shapes graph, parsed once per process (treat it as read-only)."""
    return load_turtle("shapes.ttl")


@cache
def _ontology_facts() -> Graph:
    """What the shapes look up in the vocabulary: concept types, schemes, subclasses, the
    kinds' hierarchy and production chain, and the slugs messages name concepts by."""
    vocabulary = load_vocabulary()
    facts = Graph()
    for predicate in (
        RDF.type,
        SKOS.inScheme,
        RDFS.subClassOf,
        SKOS.broader,
        SKOS.notation,
        HER.madeFromKind,
    ):
        facts += vocabulary.triples((None, predicate, None))
    return facts


def _show(node: Node | None, graph: Graph) -> str | None:
    """A node as a person reads it: a vocabulary concept by its slug, an IRI in full."""
    if node is None:
        return None
    if isinstance(node, URIRef):
        return slug_of(node) or str(node)
    if isinstance(node, Literal):
        return node.n3(graph.namespace_manager)
    if isinstance(node, BNode):
        return f"_:{node}"
    return str(node)


def _as_string(node: Node | None, graph: Graph) -> str | None:
    if node is None:
        return None
    if isinstance(node, URIRef):
        return str(node)
    return _show(node, graph)


def _path_text(path: Node | None, graph: Graph) -> str | None:
    if path is None:
        return None
    if isinstance(path, URIRef):
        return graph.namespace_manager.normalizeUri(path)
    return f"_:{path}"  # a complex path; none of our shapes use one


def _named_shape(shape: Node | None) -> URIRef | None:
    """The named shape a result comes from: itself, or the node shape owning a property shape."""
    if isinstance(shape, URIRef):
        return shape
    # pyshacl keeps blank node ids when it copies a property shape into the report.
    owner = load_shapes().value(predicate=SH.property, object=shape) if shape is not None else None
    return owner if isinstance(owner, URIRef) else None


def _result(report: Graph, node: Node) -> ValidationResult:
    focus = report.value(node, SH.focusNode)
    value = report.value(node, SH.value)
    template = str(report.value(node, SH.resultMessage) or "does not conform")
    message = template.replace("{$value}", _show(value, report) or "(none)").replace(
        "{$this}", _show(focus, report) or "(none)"
    )
    severity = report.value(node, SH.resultSeverity)
    shape = _named_shape(report.value(node, SH.sourceShape))
    return {
        "focus_node": _as_string(focus, report),
        "path": _path_text(report.value(node, SH.resultPath), report),
        "value": _as_string(value, report),
        "message": message,
        "severity": str(severity).removeprefix(str(SH)) if severity is not None else None,
        "source_shape": str(shape) if shape is not None else None,
    }


def validate(data: Graph) -> ValidationReport:
    """Validate a graph against the shapes, with the vocabulary as the ontology graph.

    Parameters
    ----------
    data : rdflib.Graph
        Usually ``record_to_graph(...)`` plus ``<iri> a crm:E22_Human-Made_Object`` for each
        referenced object that exists; left unchanged.

    Returns
    -------
    ValidationReport
    """
    # pyshacl's ont_graph mixes in only RDFS/OWL axioms, not SKOS concepts, so the
    # vocabulary facts are merged here; the merged copy is ours, so pyshacl works in place.
    merged = Graph()
    merged += _ontology_facts()
    merged += data
    _, report_graph, _ = shacl_validate(
        merged,
        shacl_graph=load_shapes(),
        inference="none",
        advanced=True,  # for the SPARQL target of her:DescribedObjectShape
        inplace=True,
        allow_warnings=True,
    )
    assert isinstance(report_graph, Graph)
    bind_all(report_graph)
    # Only top-level results: nested sh:detail results repeat them from inside sh:node.
    top_level = report_graph.objects(predicate=SH.result)
    results = sorted(
        (_result(report_graph, node) for node in top_level),
        key=lambda r: tuple(r[key] or "" for key in ("focus_node", "path", "message", "value")),
    )
    conforms = not any(r["severity"] == "Violation" for r in results)
    lines = [f"Conforms: {conforms}"] + [
        f"[{r['severity']}] {r['focus_node']}"
        + (f" {r['path']}" if r["path"] else "")
        + f": {r['message']}"
        for r in results
    ]
    return ValidationReport(conforms, results, "\n".join(lines))
