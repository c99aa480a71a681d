"""Signing in and out of the pages with an API key (service.web.session)."""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Depends, Form, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from service.errors import Forbidden, Unauthorized
from service.keys.service import KeyService
from service.web import session as web_session
from service.web.pages import mark_page
from service.web.render import page

router = APIRouter(include_in_schema=False, dependencies=[Depends(mark_page)])


def _local(target: str | None) -> str:
    """Where to go after signing in: a path of this site, never another site."""
    if not target:
        return "/"
    parts = urlsplit(target)
    if parts.scheme or parts.netloc or not target.startswith("/") or target.startswith("//"):
        return "/"
    return target


@router.get("/sign-in", response_class=HTMLResponse)
async def sign_in_form(request: Request, next: str | None = None) -> HTMLResponse:  # noqa: A002
    return _form(request, _local(next), error=None)


def _form(request: Request, target: str, error: str | None, status_code: int = 200) -> HTMLResponse:
    token = web_session.sign_in_token(request)
    response = page(
        request, "sign_in.html", status_code=status_code, next=target, error=error,
        sign_in_token=token,
    )  # fmt: skip
    web_session.offer_sign_in(response, request, token)
    return response


@router.post("/sign-in", response_class=HTMLResponse)
def sign_in(
    request: Request,
    key: Annotated[str, Form(max_length=200)],
    next: Annotated[str, Form(max_length=2000)] = "/",  # noqa: A002
    csrf_token: Annotated[str, Form(max_length=200)] = "",
) -> Response:
    if not web_session.sign_in_token_ok(request, csrf_token):
        # a form another site made, or ours kept open past an hour: offer a fresh one
        return _form(
            request, _local(next), status_code=403,
            error="This sign-in form has expired or came from another site: sign in again here.",
        )  # fmt: skip
    # its own session, not SessionDep's: that one would read the cookie of a visitor signed
    # in already (changing keys), and refuse this form's post for want of a CSRF token
    try:
        with request.app.state.session_factory() as session:
            KeyService(session).authenticate(key.strip())
    except Unauthorized as exc:
        return _form(
            request, _local(next), status_code=401,
            error=f"That key does not sign in: {exc.detail}.",
        )  # fmt: skip
    response = RedirectResponse(_local(next), status_code=303)
    web_session.sign_in(response, request, key.strip())
    response.delete_cookie(web_session.SIGN_IN_COOKIE, path="/sign-in")
    return response


@router.post("/sign-out")
def sign_out(
    request: Request,
    csrf_token: Annotated[str, Form(max_length=200)] = "",
) -> Response:
    secret = web_session.cookie_secret(request)
    if secret is not None and not web_session.csrf_ok(secret, csrf_token):
        raise Forbidden("signing out needs the form's CSRF token: sign out from a page of ours")
    response = RedirectResponse("/", status_code=303)
    web_session.sign_out(response)
    return response
