"""Signing in on the pages: the API key kept in a cookie, and the token that keeps other
sites from writing with it.

The cookie holds the key itself (HttpOnly: no script reads it; SameSite=Strict: no other
site's link or form sends it; Secure behind HTTPS). A write that the cookie authenticates
must also carry the CSRF token, an HMAC of the key that only our pages know: as a form field
or as the ``X-CSRF-Token`` header of the pages' own requests. A key sent as
``Authorization: Bearer`` needs no token: no browser adds that header by itself.

The sign-in form has no key to derive a token from, so its token is a random value sent both
in the form and in a cookie of its own (SameSite=Strict, so another site's form posts without
it): a post whose two values differ is refused, and no other site can sign a visitor in with
the other site's key ("login CSRF").
"""

from __future__ import annotations

import hashlib
import hmac
import secrets

from starlette.requests import Request
from starlette.responses import Response

COOKIE = "heritage_key"
SIGN_IN_COOKIE = "heritage_sign_in"
CSRF_HEADER = "x-csrf-token"
CSRF_FIELD = "csrf_token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: a sign-in lasts a working day; the key's own expiry and revocation still apply
MAX_AGE_SECONDS = 12 * 3600
#: time to fill in the sign-in form
SIGN_IN_FORM_SECONDS = 3600


def csrf_token(secret: str) -> str:
    return hmac.new(secret.encode(), b"heritage csrf", hashlib.sha256).hexdigest()[:40]


def csrf_ok(secret: str, token: str | None) -> bool:
    return token is not None and hmac.compare_digest(csrf_token(secret), token)


def cookie_secret(request: Request) -> str | None:
    secret = request.cookies.get(COOKIE, "").strip()
    return secret or None


def _strict_cookie(
    response: Response, request: Request, name: str, value: str, *, max_age: int, path: str
) -> None:
    """A cookie no script reads and no other site's request carries (Secure behind HTTPS)."""
    response.set_cookie(
        name,
        value,
        max_age=max_age,
        path=path,
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )


def sign_in(response: Response, request: Request, secret: str) -> None:
    _strict_cookie(response, request, COOKIE, secret, max_age=MAX_AGE_SECONDS, path="/")


def sign_out(response: Response) -> None:
    response.delete_cookie(COOKIE, path="/", httponly=True, samesite="strict")


def sign_in_token(request: Request) -> str:
    """The sign-in form's token: the one its cookie holds already, else a new one."""
    held = request.cookies.get(SIGN_IN_COOKIE, "")
    return held if len(held) == 43 else secrets.token_urlsafe(32)


def offer_sign_in(response: Response, request: Request, token: str) -> None:
    _strict_cookie(
        response, request, SIGN_IN_COOKIE, token, max_age=SIGN_IN_FORM_SECONDS, path="/sign-in"
    )


def sign_in_token_ok(request: Request, token: str) -> bool:
    held = request.cookies.get(SIGN_IN_COOKIE, "")
    return bool(held) and bool(token) and hmac.compare_digest(held, token)
