"""Signing in on the pages: the API key kept in a cookie, and the token that keeps other
sites from writing with it.

The cookie holds the key itself (HttpOnly: no script reads it; SameSite=Strict: no other
site's link or form sends it; Secure behind HTTPS). A write that the cookie authenticates
must also carry the CSRF token, an HMAC of the key that only our pages know: as a form field
or as the ``X-CSRF-Token`` header of the pages' own requests. A key sent as
``Authorization: Bearer`` needs no token: no browser adds that header by itself.
"""

from __future__ import annotations

import hashlib
import hmac

from starlette.requests import Request
from starlette.responses import Response

COOKIE = "heritage_key"
CSRF_HEADER = "x-csrf-token"
CSRF_FIELD = "csrf_token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
#: a sign-in lasts a working day; the key's own expiry and revocation still apply
MAX_AGE_SECONDS = 12 * 3600


def csrf_token(secret: str) -> str:
    return hmac.new(secret.encode(), b"heritage csrf", hashlib.sha256).hexdigest()[:40]


def csrf_ok(secret: str, token: str | None) -> bool:
    return token is not None and hmac.compare_digest(csrf_token(secret), token)


def cookie_secret(request: Request) -> str | None:
    secret = request.cookies.get(COOKIE, "").strip()
    return secret or None


def sign_in(response: Response, request: Request, secret: str) -> None:
    response.set_cookie(
        COOKIE,
        secret,
        max_age=MAX_AGE_SECONDS,
        path="/",
        httponly=True,
        samesite="strict",
        secure=request.url.scheme == "https",
    )


def sign_out(response: Response) -> None:
    response.delete_cookie(COOKIE, path="/", httponly=True, samesite="strict")
