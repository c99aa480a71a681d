"""A bound on JSON request bodies: a record or an order is a few kB; a body past the limit
is a 413 problem before it is read whole (a 150 MB description once grew the API to 1.6 GB).
Uploads are multipart and bounded by their own limit (`max_upload_bytes`)."""

from __future__ import annotations

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.errors import PayloadTooLarge, problem, problem_response

JSON_TYPES = (b"application/json", b"application/merge-patch+json")


class JsonBodyLimitMiddleware:
    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not self._is_json(scope):
            await self.app(scope, receive, send)
            return
        declared = dict(scope.get("headers", [])).get(b"content-length", b"")
        if declared.isdigit() and int(declared) > self.max_bytes:
            await self._refuse(scope, receive, send)
            return
        # read it here, bounded (the app reads a JSON body whole anyway), then hand it on
        body = bytearray()
        while True:
            message = await receive()
            if message["type"] != "http.request":  # the client went away
                return
            body += message.get("body", b"")
            if len(body) > self.max_bytes:  # a chunked body that declared nothing
                await self._refuse(scope, receive, send)
                return
            if not message.get("more_body", False):
                break
        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if replayed:
                return await receive()  # e.g. the disconnect
            replayed = True
            return {"type": "http.request", "body": bytes(body), "more_body": False}

        await self.app(scope, replay, send)

    @staticmethod
    def _is_json(scope: Scope) -> bool:
        kind = dict(scope.get("headers", [])).get(b"content-type", b"").split(b";")[0].strip()
        return kind.lower() in JSON_TYPES

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        body = problem(
            413,
            "The request body is too large",
            f"a JSON body may be at most {self.max_bytes:,} bytes (a record's texts have "
            "their own maxima: see the OpenAPI schema)",
            type_slug=PayloadTooLarge.type_slug,
            instance=scope.get("path"),
            limit_bytes=self.max_bytes,
        )
        await problem_response(body)(scope, receive, send)
