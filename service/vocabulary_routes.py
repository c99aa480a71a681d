"""The project's vocabulary, so curators can see which terms a record may use."""

from __future__ import annotations

from fastapi import APIRouter

from ontology.vocabulary import SCHEMES, concepts_in

router = APIRouter(tags=["objects"])


@router.get("/vocabulary")
def get_vocabulary() -> dict[str, dict[str, str]]:
    """Every facet (object types, materials, patterns, ...) with its terms: slug -> label.
    Records name terms by slug."""
    return {scheme: concepts_in(scheme) for scheme in SCHEMES}
