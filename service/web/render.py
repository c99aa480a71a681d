"""Rendering a page: the templates, what every page knows (who is signed in, what their role
may do, the CSRF token), and the HTML form of an error."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from fastapi import Request
from fastapi.responses import HTMLResponse
from fastapi.templating import Jinja2Templates
from markupsafe import Markup

from service import __version__
from service.deps import SignedIn
from service.keys.permissions import Permission, role_allows
from service.web import session as web_session

HERE = Path(__file__).parent
STATIC = HERE / "static"
templates = Jinja2Templates(directory=HERE / "templates")

#: The pages' navigation: (path, label, the permission it needs or None).
NAVIGATION: tuple[tuple[str, str, Permission | None], ...] = (
    ("/", "Collection", None),
    ("/upload", "Upload", Permission.write_collection),
    ("/suggestions", "Suggestions", Permission.write_collection),
    ("/sparql", "SPARQL", None),
    ("/docs", "API", None),
)


def asset(path: str) -> str:
    """The URL of one of our static files, its version in the query so a new release is
    fetched again while an unchanged one stays cached."""
    return f"/static/{path}?v={__version__}"


def _json_script(value: Any) -> Markup:
    # JSON for a <script type="application/json">: "</" escaped so no string closes it
    return Markup(json.dumps(value).replace("</", "<\\/"))


templates.env.globals.update(asset=asset, version=__version__)
templates.env.filters["json_script"] = _json_script


class Visitor:
    """Who is looking: their key (None signed out), what they may do, their CSRF token."""

    def __init__(self, request: Request) -> None:
        self.key: SignedIn | None = getattr(request.state, "signed_in", None)
        secret = web_session.cookie_secret(request)
        self.csrf = web_session.csrf_token(secret) if secret and self.key else ""

    @property
    def role(self) -> str | None:
        return self.key.role if self.key else None

    def may(self, permission: str) -> bool:
        return self.key is not None and role_allows(self.key.role, Permission(permission))


def page(
    request: Request, template: str, *, status_code: int = 200, **context: Any
) -> HTMLResponse:
    visitor = Visitor(request)
    navigation = [
        (path, label)
        for path, label, needs in NAVIGATION
        if needs is None or visitor.may(needs.value)
    ]
    response = templates.TemplateResponse(
        request,
        template,
        {"visitor": visitor, "navigation": navigation, "path": request.url.path, **context},
        status_code=status_code,
    )
    # Pages depend on who is signed in: never shared by a cache
    response.headers["Cache-Control"] = "private, no-cache"
    return response


def error_page(request: Request, problem: dict[str, Any]) -> HTMLResponse:
    """A problem (RFC 9457) as a page, for a visitor of the pages rather than an API client."""
    return page(request, "error.html", status_code=int(problem["status"]), problem=problem)
