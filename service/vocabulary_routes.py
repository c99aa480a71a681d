"""The project's vocabulary, so curators can see which terms a record may use."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from ontology.jsonld import load_context
from ontology.vocabulary import SCHEMES, concepts_in

router = APIRouter(tags=["objects"])


@router.get("/vocabulary")
def get_vocabulary() -> dict[str, dict[str, str]]:
    """Every facet (object types, materials, patterns, ...) with its terms: slug -> label.
    Records name terms by slug."""
    return {scheme: concepts_in(scheme) for scheme in SCHEMES}


@router.get(
    "/context.jsonld",
    response_class=JSONResponse,
    responses={200: {"content": {"application/ld+json": {}}, "description": "The context"}},
)
def get_jsonld_context() -> JSONResponse:
    """The JSON-LD context the compacted records refer to (Linked Art's names where Linked
    Art means the same CRM term)."""
    return JSONResponse(
        load_context(),
        media_type="application/ld+json",
        headers={"Cache-Control": "public, max-age=86400", "Access-Control-Allow-Origin": "*"},
    )
