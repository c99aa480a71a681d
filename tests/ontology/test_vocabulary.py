"""The vocabulary: complete SKOS for every concept, and only verified external identifiers."""

from __future__ import annotations

import pytest
from rdflib import Literal, URIRef

from ontology.namespaces import AAT, CRM, CRMDIG, CRMDIG_FORTH, FISH, HER, OWL, RDF, RDFS, SKOS, XSD
from ontology.vocabulary import (
    SCHEMES,
    concept,
    concepts_in,
    load_crmdig_alignment,
    load_vocabulary,
    scheme_iri,
)

# What the brief fixed for each facet (cornice and the identifier types are additions).
EXPECTED_CONCEPTS = {
    "object-types": {"moulding", "mould", "buck", "running-mould", "cornice"},
    "techniques": {"casting", "running", "carving"},
    "materials": {
        "plaster", "composition-plaster", "hardwood", "softwood", "resin", "silicone",
    },
    "patterns": {
        "egg-and-dart", "bead-and-reel", "dentil", "fret", "greek-key", "meander",
        "guilloche", "rope", "anthemion-palmette", "leaf", "plain",
    },
    "motifs": {
        "egg", "dart", "bead", "reel", "anthemion", "palmette", "acanthus", "rosette", "key",
    },
    "styles": {"regency", "neoclassical", "greek-revival", "gothic-revival"},
    "cross-sections": {
        "fillet", "ovolo", "cyma-recta", "cyma-reversa", "cavetto", "astragal", "torus",
    },
    "identifier-types": {"accession", "sha256", "filename"},
}  # fmt: skip

# Checked by hand; nothing else may appear as a match.
VERIFIED_EXACT_MATCHES = {
    ("fret", AAT["300010155"]),
    ("greek-key", AAT["300010163"]),
    ("meander", AAT["300165279"]),
    ("anthemion", AAT["300009982"]),
    ("palmette", AAT["300009995"]),
    ("acanthus", AAT["300164902"]),
    ("guilloche", AAT["300032286"]),
    ("rosette", AAT["300009972"]),
    ("plaster", AAT["300014922"]),
    ("egg-and-dart", FISH["137729"]),
    ("bead-and-reel", FISH["137431"]),
    ("dentil", FISH["137676"]),
    ("cornice", FISH["137614"]),
    ("moulding", FISH["137990"]),
    ("anthemion", FISH["137324"]),
    ("palmette", FISH["138886"]),
    ("acanthus", FISH["137246"]),
    ("greek-key", FISH["137919"]),
    ("guilloche", FISH["137830"]),
    ("rosette", FISH["138184"]),
}
VERIFIED_CLOSE_MATCHES = {("regency", AAT["300021231"])}


def concept_iris() -> set[URIRef]:
    return {s for s in load_vocabulary().subjects(RDF.type, SKOS.Concept) if isinstance(s, URIRef)}


def matches(predicate: URIRef) -> set[tuple[str, URIRef]]:
    vocabulary = load_vocabulary()
    return {
        (str(s).removeprefix(str(HER)), o)
        for s, o in vocabulary.subject_objects(predicate)
        if isinstance(o, URIRef)
    }


def test_vocabulary_loads_once_from_the_package() -> None:
    assert load_vocabulary() is load_vocabulary()
    assert len(load_vocabulary()) > 300


def test_each_facet_is_a_scheme_with_exactly_its_concepts() -> None:
    assert set(SCHEMES) == set(EXPECTED_CONCEPTS)
    vocabulary = load_vocabulary()
    for scheme, slugs in EXPECTED_CONCEPTS.items():
        assert (scheme_iri(scheme), RDF.type, SKOS.ConceptScheme) in vocabulary
        assert set(concepts_in(scheme)) == slugs, scheme


def test_every_concept_has_label_scheme_and_notation() -> None:
    vocabulary = load_vocabulary()
    for iri in concept_iris():
        slug = str(iri).removeprefix(str(HER))
        assert iri == HER[slug]
        labels = [o for o in vocabulary.objects(iri, SKOS.prefLabel) if isinstance(o, Literal)]
        assert [label.language for label in labels] == ["en"], slug
        schemes = set(vocabulary.objects(iri, SKOS.inScheme))
        assert len(schemes) == 1 and schemes <= {scheme_iri(s) for s in SCHEMES}, slug
        assert list(vocabulary.objects(iri, SKOS.notation)) == [Literal(slug)], slug
        assert (iri, RDF.type, CRM.E55_Type) in vocabulary, slug
        assert vocabulary.value(iri, SKOS.definition) is not None, slug


def test_slugs_are_unique_across_schemes() -> None:
    vocabulary = load_vocabulary()
    notations = [str(o) for o in vocabulary.objects(None, SKOS.notation)]
    assert len(notations) == len(set(notations)) == len(concept_iris())
    assert not set(notations) & set(SCHEMES)


def test_materials_are_crm_materials() -> None:
    vocabulary = load_vocabulary()
    for slug in concepts_in("materials"):
        assert (HER[slug], RDF.type, CRM.E57_Material) in vocabulary


def test_natural_alternative_labels() -> None:
    vocabulary = load_vocabulary()
    greek_key = set(vocabulary.objects(HER["greek-key"], SKOS.altLabel))
    assert Literal("key pattern", lang="en") in greek_key
    assert Literal("waterleaf", lang="en") in set(vocabulary.objects(HER["leaf"], SKOS.altLabel))


def test_external_matches_are_exactly_the_verified_ones() -> None:
    assert matches(SKOS.exactMatch) == VERIFIED_EXACT_MATCHES
    assert matches(SKOS.closeMatch) == VERIFIED_CLOSE_MATCHES
    for predicate in (SKOS.broadMatch, SKOS.narrowMatch, SKOS.relatedMatch, OWL.sameAs):
        assert not matches(predicate)


def test_regency_explains_why_it_is_only_a_close_match() -> None:
    note = load_vocabulary().value(HER["regency"], SKOS.editorialNote)
    assert note is not None and "could not be verified offline" in str(note)
    assert "British Regency" in str(note)


def test_project_terms_are_declared_with_label_and_comment() -> None:
    vocabulary = load_vocabulary()
    for name in (
        "installedAt", "mediaType", "byteSize", "softwareVersion", "derivationKind",
        "confidence", "method", "usedNeighbour", "reviewStatus", "PatternVisualItem",
        "MotifVisualItem", "CrossSectionVisualItem", "StyleVisualItem",
    ):  # fmt: skip
        assert vocabulary.value(HER[name], RDFS.label) is not None, name
        assert vocabulary.value(HER[name], RDFS.comment) is not None, name
    assert (
        HER.installedAt,
        RDFS.subPropertyOf,
        CRM.P53_has_former_or_current_location,
    ) in vocabulary
    assert (HER.confidence, RDFS.range, XSD.decimal) in vocabulary


def test_concept_lookup() -> None:
    assert concept("egg-and-dart") == HER["egg-and-dart"]
    assert concept("egg-and-dart", "patterns") == HER["egg-and-dart"]
    assert concept("egg-and-dart", "motifs") is None
    assert concept("zigzag-of-doom") is None
    assert concepts_in("styles")["greek-revival"] == "Greek Revival"


def test_unknown_scheme_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="no concept scheme 'colours'"):
        concepts_in("colours")


def test_crmdig_alignment_is_both_ways_equivalent_and_in_the_chosen_namespace() -> None:
    alignment = load_crmdig_alignment()
    pairs = list(alignment.subject_objects(OWL.equivalentClass)) + list(
        alignment.subject_objects(OWL.equivalentProperty)
    )
    assert pairs
    for ours, forth in pairs:
        assert str(ours).startswith(str(CRMDIG)) and str(forth).startswith(str(CRMDIG_FORTH))
        assert str(ours).removeprefix(str(CRMDIG)) == str(forth).removeprefix(str(CRMDIG_FORTH))
