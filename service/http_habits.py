"""The HTTP habits clients expect of every response, in one ASGI layer (issue 19):

* **security headers**: ``X-Content-Type-Options: nosniff``, ``Content-Security-Policy:
  frame-ancestors 'none'`` (with ``X-Frame-Options: DENY`` for older browsers) and
  ``Referrer-Policy: no-referrer``, unless a route set its own;
* **HEAD** on every ``GET`` route: answered as the ``GET`` would be, its headers kept
  (``Content-Length`` included) and its body dropped;
* **conditional GET**: a ``GET`` or ``HEAD`` answered 200 with an ``ETag`` that
  ``If-None-Match`` names (or ``*``) becomes a 304 with no body.

Paging (``Link: rel=next/prev``, bounded offsets) is :mod:`service.paging`; CORS is
Starlette's middleware, configured by ``HERITAGE_CORS_ORIGINS``.
"""

from __future__ import annotations

from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.access.gate import Gated

__all__ = ["SECURITY_HEADERS", "HttpHabitsMiddleware", "cache_scope"]

SECURITY_HEADERS: tuple[tuple[bytes, bytes], ...] = (
    (b"x-content-type-options", b"nosniff"),
    (b"content-security-policy", b"frame-ancestors 'none'"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
)
# what a 304 keeps of the 200's headers (RFC 9110 §15.4.5), the security headers too
_NOT_MODIFIED_KEEP = {
    b"etag", b"cache-control", b"content-location", b"date", b"expires", b"vary",
    b"last-modified", b"server-timing", b"link", *(name for name, _ in SECURITY_HEADERS),
}  # fmt: skip


def cache_scope(row: Gated, max_age: int | None = None) -> dict[str, str]:
    """``Cache-Control`` for a gated row's file: a shared cache may keep it only when anyone
    may see it."""
    scope = "public" if row.access_level == 0 and row.owner_key_id is None else "private"
    return {"Cache-Control": scope if max_age is None else f"{scope}, max-age={max_age}"}


def _with_vary_authorization(headers: list[tuple[bytes, bytes]]) -> list[tuple[bytes, bytes]]:
    # what every answer shows depends on the key it was asked with (service.access)
    for i, (name, value) in enumerate(headers):
        if name.lower() == b"vary":
            if b"authorization" not in value.lower() and value.strip() != b"*":
                headers[i] = (name, value + b", Authorization")
            return headers
    return [*headers, (b"vary", b"Authorization")]


def _matches(if_none_match: str, etag: str) -> bool:
    """RFC 9110 §13.1.2's weak comparison: ``*``, or any listed tag equal to ``etag``
    once a ``W/`` prefix is set aside."""
    if if_none_match.strip() == "*":
        return True
    ours = etag.strip().removeprefix("W/")
    return any(tag.strip().removeprefix("W/") == ours for tag in if_none_match.split(","))


class HttpHabitsMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        head = scope["method"] == "HEAD"
        if head:  # routed as the GET it mirrors
            scope = {**scope, "method": "GET"}
        conditional = None
        if scope["method"] == "GET":
            for name, value in scope.get("headers", []):
                if name == b"if-none-match":
                    conditional = value.decode("latin-1")
        state: dict[str, Any] = {"drop_body": head}

        async def send_with_habits(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                present = {name.lower() for name, _ in headers}
                headers += [h for h in SECURITY_HEADERS if h[0] not in present]
                headers = _with_vary_authorization(headers)
                etag = next((v.decode("latin-1") for n, v in headers if n.lower() == b"etag"), None)
                fresh = conditional is not None and etag is not None and _matches(conditional, etag)
                if message["status"] == 200 and fresh:
                    headers = [(n, v) for n, v in headers if n.lower() in _NOT_MODIFIED_KEEP]
                    message = {**message, "status": 304, "headers": headers}
                    state["drop_body"] = True
                else:
                    message = {**message, "headers": headers}
            elif message["type"] == "http.response.body" and state["drop_body"]:
                message = {**message, "body": b""}
            await send(message)

        await self.app(scope, receive, send_with_habits)
