"""The controlled vocabulary (``vocabulary.ttl``), loaded once and looked up by slug."""

from __future__ import annotations

from functools import cache
from importlib.resources import files
from typing import NamedTuple

from rdflib import Graph, Literal, URIRef

from ontology.namespaces import HER, RDF, SKOS, bind_all

__all__ = [
    "SCHEMES",
    "Concept",
    "concept",
    "label_of",
    "matches_of",
    "concepts_in",
    "load_crmdig_alignment",
    "load_turtle",
    "load_vocabulary",
    "scheme_iri",
    "slug_of",
]

# Facets a record draws concepts from, by scheme slug; the scheme's IRI is HER[slug].
SCHEMES: tuple[str, ...] = (
    "object-types",
    "techniques",
    "materials",
    "patterns",
    "motifs",
    "styles",
    "cross-sections",
    "identifier-types",
)


class Concept(NamedTuple):
    """A vocabulary concept: its IRI, English preferred label and the schemes it is in."""

    iri: URIRef
    label: str
    schemes: frozenset[str]


def load_turtle(name: str) -> Graph:
    """Parse one of the Turtle files shipped in the ``ontology`` package.

    Parameters
    ----------
    name : str
        File name inside the package, e.g. ``"shapes.ttl"``.

    Returns
    -------
    rdflib.Graph
        A new graph with the project's prefixes bound.
    """
    text = files("ontology").joinpath(name).read_text(encoding="utf-8")
    return bind_all(Graph()).parse(data=text, format="turtle")


@cache
def load_vocabulary() -> Graph:
    """The vocabulary graph: concept schemes, concepts and the project's own terms.

    Returns
    -------
    rdflib.Graph
        Parsed once per process and shared: treat it as read-only (copy it to change it).
    """
    return load_turtle("vocabulary.ttl")


@cache
def load_crmdig_alignment() -> Graph:
    """The owl equivalences between the two CRMdig namespaces (shared, read-only)."""
    return load_turtle("crmdig_alignment.ttl")


def scheme_iri(scheme_slug: str) -> URIRef:
    """The IRI of a concept scheme, e.g. ``her:patterns``; ValueError if there is no such one.

    Parameters
    ----------
    scheme_slug : str
        One of :data:`SCHEMES`.

    Returns
    -------
    rdflib.URIRef
    """
    if scheme_slug not in SCHEMES:
        raise ValueError(f"no concept scheme {scheme_slug!r}; the schemes are {', '.join(SCHEMES)}")
    return HER[scheme_slug]


def slug_of(iri: URIRef) -> str | None:
    """The slug of a project IRI (``her:egg-and-dart`` -> ``"egg-and-dart"``), else None."""
    text = str(iri)
    return text[len(HER) :] if text.startswith(str(HER)) else None


@cache
def _concepts() -> dict[str, Concept]:
    graph = load_vocabulary()
    index: dict[str, Concept] = {}
    for iri in graph.subjects(RDF.type, SKOS.Concept):
        assert isinstance(iri, URIRef)
        slug = slug_of(iri)
        if slug is None:
            continue
        labels = [o for o in graph.objects(iri, SKOS.prefLabel) if isinstance(o, Literal)]
        english = [label for label in labels if label.language == "en"] or labels
        schemes = frozenset(
            scheme
            for scheme in (slug_of(s) for s in graph.objects(iri, SKOS.inScheme))  # type: ignore[arg-type]
            if scheme is not None
        )
        index[slug] = Concept(iri, str(english[0]) if english else slug, schemes)
    return index


def concept(slug: str, scheme_slug: str | None = None) -> URIRef | None:
    """The IRI of the concept with this slug, or None if the vocabulary has no such concept.

    Parameters
    ----------
    slug : str
        The concept's ``skos:notation``, e.g. ``"egg-and-dart"``.
    scheme_slug : str, optional
        When given, only a concept in this scheme counts.

    Returns
    -------
    rdflib.URIRef or None
    """
    found = _concepts().get(slug)
    if found is None or (scheme_slug is not None and scheme_slug not in found.schemes):
        return None
    return found.iri


def concepts_in(scheme_slug: str) -> dict[str, str]:
    """Every concept of one scheme, as slug -> English preferred label, sorted by slug.

    Parameters
    ----------
    scheme_slug : str
        One of :data:`SCHEMES`, e.g. ``"materials"``.

    Returns
    -------
    dict of str to str

    Raises
    ------
    ValueError
        If there is no such scheme.
    """
    scheme_iri(scheme_slug)
    return {
        slug: found.label
        for slug, found in sorted(_concepts().items())
        if scheme_slug in found.schemes
    }


@cache
def related(slug: str) -> frozenset[str]:
    """The slugs of the concepts ``skos:related`` to this one, either way round: the motifs
    a pattern is composed of (seed 001 §4), or the patterns a motif belongs to."""
    iri = concept(slug)
    if iri is None:
        return frozenset()
    graph = load_vocabulary()
    linked = set(graph.objects(iri, SKOS.related)) | set(graph.subjects(SKOS.related, iri))
    return frozenset(s for s in (slug_of(node) for node in linked if isinstance(node, URIRef)) if s)


@cache
def made_from_kinds(kind: str) -> frozenset[str]:
    """The object types an object of ``kind`` may be produced from (``her:madeFromKind`` of the
    kind or a broader one, with their narrower kinds); empty when the chain says nothing."""
    graph = load_vocabulary()
    iri = concept(kind, "object-types")
    if iri is None:
        return frozenset()
    stages = {iri, *graph.transitive_objects(iri, SKOS.broader)}
    allowed = {
        source
        for stage in stages
        for source in graph.objects(stage, HER.madeFromKind)
        if isinstance(source, URIRef)
    }
    if not allowed:
        return frozenset()
    return frozenset(
        slug
        for slug in concepts_in("object-types")
        if {concept(slug), *graph.transitive_objects(concept(slug), SKOS.broader)} & allowed
    )


def label_of(slug: str) -> str:
    """The concept's English preferred label; the slug itself when the vocabulary lacks it."""
    found = _concepts().get(slug)
    return found.label if found is not None else slug


@cache
def matches_of(slug: str) -> tuple[str, ...]:
    """The IRIs (Getty AAT, Historic England FISH) the concept is an exact or close match of,
    sorted; empty when it has none or there is no such concept."""
    found = _concepts().get(slug)
    if found is None:
        return ()
    graph = load_vocabulary()
    linked = {
        *graph.objects(found.iri, SKOS.exactMatch),
        *graph.objects(found.iri, SKOS.closeMatch),
    }
    return tuple(sorted(str(iri) for iri in linked if isinstance(iri, URIRef)))
