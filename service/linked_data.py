"""One resource, several representations: JSON for applications, RDF for linked data."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import Request
from fastapi.responses import JSONResponse, RedirectResponse, Response
from rdflib import Graph

from ontology.jsonld import EXPANDED_PROFILE, compacted
from ontology.namespaces import bind_all
from service.errors import NotAcceptable
from service.negotiation import negotiate

JSON = "application/json"
JSON_LD = "application/ld+json"
RDF_FORMATS = {  # media type -> rdflib serializer
    "text/turtle": "turtle",
    JSON_LD: "json-ld",
    "application/rdf+xml": "xml",
    "application/n-triples": "nt",
}
OFFERS = [JSON, *RDF_FORMATS]
HTML = "text/html"
NEGOTIATED_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {"content": {media: {} for media in RDF_FORMATS}},
    406: {"description": "None of the offered representations is acceptable"},
}


def represent(
    request: Request,
    json_body: Callable[[], Any],
    graph: Callable[[], Graph],
    headers: dict[str, str] | None = None,
    page: str | None = None,
) -> Response:
    """JSON or one of the RDF serialisations, whichever the Accept header prefers; a browser
    (preferring HTML) following the resource's IRI is sent to its ``page`` instead (303, as
    the W3C's "Cool URIs for the Semantic Web" has it for a thing and its description)."""
    offers = [*OFFERS, HTML] if page else OFFERS  # last: ``*/*`` alone still gets JSON
    chosen = negotiate(request.headers.get("accept"), offers)
    if chosen is None:
        raise NotAcceptable(f"this resource is available as {', '.join(offers)}")
    vary = {"Vary": "Accept", **(headers or {})}
    if chosen == HTML and page:
        return RedirectResponse(page, status_code=303, headers={"Vary": "Accept"})
    if chosen == JSON:
        return JSONResponse(json_body(), headers=vary)
    return rdf_response(graph(), chosen, vary, request=request)


def rdf_response(
    graph: Graph,
    media_type: str,
    headers: dict[str, str] | None = None,
    *,
    request: Request,
) -> Response:
    bind_all(graph)
    if media_type == JSON_LD and not _asks_expanded(request):
        # compacted with the published context, as a JSON-LD user expects
        body = compacted(graph, context_url(request))
    else:
        body = graph.serialize(format=RDF_FORMATS[media_type], encoding="utf-8")
    return Response(body, media_type=media_type, headers=headers or {"Vary": "Accept"})


def context_url(request: Request) -> str:
    """Where the JSON-LD context is published: ``{base}context.jsonld``."""
    return f"{request.app.state.settings.base_iri}context.jsonld"


def _asks_expanded(request: Request) -> bool:
    return EXPANDED_PROFILE in request.headers.get("accept", "")
