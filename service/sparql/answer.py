"""Answering one SPARQL request: check the query, negotiate the format, take a gate slot
(anonymous callers are capped, API keys are not), then proxy it to the store and release the
slot once the store's work is over."""

from __future__ import annotations

import asyncio

from fastapi import Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from service.access.levels import PRIVATE, PUBLIC, RESTRICTED, Viewer
from service.deps import authenticate
from service.keys.models import ApiKey
from service.negotiation import negotiate
from service.rdf.store import AsyncTripleStore
from service.sparql.formats import GRAPH_ALIASES, GRAPH_TYPES, RESULT_SET_ALIASES, RESULT_SET_TYPES
from service.sparql.gate import QueryGate, Slot
from service.sparql.guard import GRAPH_FORMS, checked_form
from service.sparql.limits import QueryLimits
from service.sparql.problems import NotAcceptable, QueryTimeout, StoreNotConfigured
from service.sparql.protocol import SparqlQuery
from service.sparql.proxy import (
    DroppableStreamingResponse,
    _limited_result_set,
    _open_answer,
    _streamed,
)
from service.web.session import cookie_secret

AUDIENCE_NAMES = {PUBLIC: "public", RESTRICTED: "restricted", PRIVATE: "curators'"}


async def _answer(
    request: Request,
    sparql: SparqlQuery,
    datasets: dict[int, AsyncTripleStore],
    limits: QueryLimits,
) -> Response:
    """``datasets``: the store's datasets by the level of caller each is for; the caller's
    key (none: anyone) decides which one answers, so no query can reach past its own."""
    form = checked_form(sparql.text)
    result_set = form not in GRAPH_FORMS
    offers = RESULT_SET_TYPES if result_set else GRAPH_TYPES
    media_type = negotiate(
        request.headers.get("accept"), offers, RESULT_SET_ALIASES if result_set else GRAPH_ALIASES
    )
    if media_type is None:
        raise NotAcceptable(
            f"a {form or 'SPARQL'} answer can be sent as {', '.join(offers)}",
            acceptable=list(offers),
        )
    slot, level = await _admit(request)
    store = datasets.get(level)
    if store is None:
        slot.release()
        raise StoreNotConfigured(
            f"no dataset for {AUDIENCE_NAMES[level]} queries is configured: set "
            f"HERITAGE_SPARQL_{AUDIENCE_NAMES[level].upper()}_URL"
        )
    try:
        deadline = asyncio.get_running_loop().time() + limits.timeout_seconds
        answer = await _open_answer(store, sparql, media_type, limits, deadline)
        headers = {"Vary": "Accept"}
        if result_set and limits.max_rows > 0:
            response = await _limited_result_set(answer, media_type, headers, limits, deadline)
        else:
            response = await _streamed(answer, media_type, headers, limits, deadline)
    except QueryTimeout as exc:
        slot.release()
        if exc.store_still_working:
            _stop_runaway(request)
        raise
    except BaseException:
        slot.release()
        raise
    if isinstance(response, DroppableStreamingResponse):
        response.on_close = slot.release  # the store works until the stream ends
    else:
        slot.release()  # the whole answer is in hand: sending it costs the store nothing
    return response


def _stop_runaway(request: Request) -> None:
    """The store may still be evaluating a query we gave up on, and Oxigraph does not cancel
    every kind (sorts, VALUES joins run on for minutes): `heritage serve` sets a handler
    that recycles the embedded store. An external store is left to its own timeout."""
    handler = getattr(request.app.state, "runaway_query_handler", None)
    if handler is not None:
        handler("a query ran past its deadline")


async def _admit(request: Request) -> tuple[Slot, int]:
    """A gate slot for this request and the level its caller may see: anonymous callers
    are capped by address (429 past it); a valid API key is always admitted, an invalid one
    is a 401."""
    gate = getattr(request.app.state, "sparql_gate", None)
    if gate is None:
        settings = getattr(request.app.state, "settings", None)
        gate = request.app.state.sparql_gate = QueryGate(
            per_client=int(getattr(settings, "sparql_anonymous_per_client", 2)),
            total=int(getattr(settings, "sparql_anonymous_total", 4)),
        )
    signed_in = request.headers.get("authorization") is not None or cookie_secret(request)
    if signed_in and hasattr(request.app.state, "session_factory"):
        key = await run_in_threadpool(_authenticate, request)
        if key is not None:  # (a stale sign-in cookie is no key: anyone's gate and level)
            return gate.enter(None), Viewer.of_role(key.role).level
    return gate.enter(request.client.host if request.client else "unknown"), PUBLIC


def _authenticate(request: Request) -> ApiKey | None:
    with request.app.state.session_factory() as session:
        return authenticate(request, session)
