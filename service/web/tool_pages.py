"""The researchers' tools as pages: the API's own documentation (Swagger UI) and a SPARQL
editor (YASGUI) on /sparql, both from the vendored copies, so they work offline."""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files

from fastapi import APIRouter, Depends, Request
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse

from service.deps import SessionDep
from service.negotiation import negotiate
from service.sparql.formats import SPARQL_JSON
from service.web.pages import mark_page
from service.web.render import asset, page

router = APIRouter(include_in_schema=False)

HTML = "text/html"


@cache  # files of the installed package: read once
def example_queries() -> tuple[dict[str, str], ...]:
    """The example queries shipped with the ontology (ontology/queries), each named by its
    file and summed up by the first line of its opening comment."""
    found = []
    for entry in sorted(files("ontology").joinpath("queries").iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".rq"):
            continue
        text = entry.read_text(encoding="utf-8")
        comment = next((line for line in text.splitlines() if line.startswith("#")), "")
        name = entry.name.removesuffix(".rq").replace("_", " ")
        found.append({"name": name, "summary": comment.lstrip("# ").strip(), "query": text})
    return tuple(found)


def wants_editor(request: Request) -> bool:
    """A browser opening /sparql without a query: it wants the editor, not a 400."""
    if "query" in request.query_params:
        return False
    return negotiate(request.headers.get("accept"), [SPARQL_JSON, HTML]) == HTML


@router.get("/docs", response_class=HTMLResponse)
async def swagger_ui() -> HTMLResponse:
    page = get_swagger_ui_html(
        openapi_url="/openapi.json",
        title="Heritage 3D repository · API",
        swagger_js_url=asset("vendor/swagger-ui/swagger-ui-bundle.js"),
        swagger_css_url=asset("vendor/swagger-ui/swagger-ui.css"),
        swagger_favicon_url=asset("vendor/swagger-ui/favicon-32x32.png"),
    )
    # FastAPI's page names no language: screen readers then guess the voice (axe: serious);
    # and Swagger UI's colours that fail contrast are darkened after its own style sheet
    contrast = f'<link rel="stylesheet" href="{asset("swagger-contrast.css")}">\n</head>'
    body = (
        bytes(page.body)
        .replace(b"<html>", b'<html lang="en">', 1)
        .replace(b"</head>", contrast.encode(), 1)
    )
    return HTMLResponse(body, status_code=page.status_code)


def sparql_editor(request: Request) -> HTMLResponse:
    """The editor page: YASGUI against /sparql, with the example queries to load."""
    return page(request, "sparql.html", examples=list(example_queries()))


@cache
def vendored() -> tuple[dict[str, object], ...]:
    """The front-end packages in this build (service/web/vendor.json), those the pages serve."""
    manifest = json.loads(files("service.web").joinpath("vendor.json").read_text("utf-8"))
    served = [p for p in manifest["packages"] if str(p["dest"]).startswith("service/web/static/")]
    return tuple(served)


@router.get("/licences", response_class=HTMLResponse, dependencies=[Depends(mark_page)])
def licences(request: Request, session: SessionDep) -> HTMLResponse:
    return page(request, "licences.html", packages=vendored())
