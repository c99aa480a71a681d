"""The audit log (issue 19): every write to the API (``POST``, ``PUT``, ``PATCH``,
``DELETE``; not a SPARQL query posted as a form), refused ones too, with who made it (the key
and its role, when one authenticated), what (method, path, the answer's status) and when;
admins read it at ``GET /audit``.

Recorded once the answer has gone out, by this ASGI layer, in its own short transaction, so
no route has to remember it. A failure to record is logged, not turned into the client's
error: the write it describes has already happened.
"""

from __future__ import annotations

import logging
from typing import Any

import anyio
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from service.keys.models import AuditEntry

__all__ = ["AUDITED_METHODS", "AUDIT_KEY", "AuditMiddleware"]

log = logging.getLogger(__name__)

AUDITED_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
#: posted to, but reads: a SPARQL query sent as a form (the endpoint takes no updates)
READS_BY_POST = frozenset({"/sparql"})
#: where ``service.deps.authenticate`` leaves (key id, role) in the request's state
AUDIT_KEY = "audit_key"
_PATH_LENGTH = 500


class AuditMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] != "http"
            or scope["method"] not in AUDITED_METHODS
            or scope.get("path") in READS_BY_POST
        ):
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        answer: dict[str, int] = {"status": 500}

        async def send_noting_status(message: Message) -> None:
            if message["type"] == "http.response.start":
                answer["status"] = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_noting_status)
        finally:
            key_id, role = state.get(AUDIT_KEY, (None, None))
            entry = {
                "key_id": key_id, "role": role, "method": scope["method"],
                "path": str(scope.get("path", ""))[:_PATH_LENGTH], "status": answer["status"],
            }  # fmt: skip
            await anyio.to_thread.run_sync(_record, scope.get("app"), entry)


def _record(app: Any, entry: dict[str, Any]) -> None:
    factory = getattr(getattr(app, "state", None), "session_factory", None)
    if factory is None:  # before the lifespan started: nothing to record in
        return
    try:
        with factory() as session:
            session.add(AuditEntry(**entry))
            session.commit()
    except Exception:  # the write happened; say so in the log rather than fail its answer
        log.exception("could not record %s %s in the audit log", entry["method"], entry["path"])
