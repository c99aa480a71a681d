"""The problems (RFC 9457) the SPARQL endpoint answers with, and the helpers that build the
common ones: unavailable (with ``Retry-After``), timed out, update refused, store rejected."""

from __future__ import annotations

import logging

from service.errors import (
    AppError,
    PayloadTooLarge,
    ServiceUnavailable,
    UnsupportedMediaType,
)
from service.rdf.store import StoreRejected
from service.sparql.gate import TooManyQueries
from service.sparql.limits import QueryLimits

log = logging.getLogger(__name__)

RETRY_AFTER_SECONDS = "5"


class InvalidQuery(AppError):
    status, type_slug, title = 400, "invalid-query", "The SPARQL request is not valid"


class ReadOnlyEndpoint(AppError):
    status, type_slug, title = 403, "read-only", "This SPARQL endpoint is read-only"


class NotAcceptable(AppError):
    status, type_slug, title = 406, "not-acceptable", "No acceptable format for this answer"


class QueryTimeout(AppError):
    status, type_slug, title = 504, "query-timeout", "The query took too long"
    # our deadline passed before the store answered or cancelled: it may still be evaluating
    store_still_working = False


class StoreNotConfigured(ServiceUnavailable):
    """The store has no dataset for the caller's level (an external store configured with
    its whole-collection dataset only): nothing else may answer them."""

    type_slug, title = "dataset-not-configured", "No dataset is configured for this caller"


class FederatedQueryRefused(AppError):
    status, type_slug, title = 400, "federated-query", "This endpoint does not query other servers"


def _unavailable(detail: str) -> ServiceUnavailable:
    error = ServiceUnavailable(detail)
    error.headers["Retry-After"] = RETRY_AFTER_SECONDS
    return error


def _timed_out(limits: QueryLimits, *, store_still_working: bool = False) -> QueryTimeout:
    error = QueryTimeout(
        f"the query did not finish within {limits.timeout_seconds:g} s; "
        "make it more selective or ask for fewer results",
        timeout_seconds=limits.timeout_seconds,
    )
    error.store_still_working = store_still_working
    return error


def _refused_update() -> ReadOnlyEndpoint:
    return ReadOnlyEndpoint(
        "SPARQL Update is not accepted here; this endpoint answers queries only "
        "(SELECT, ASK, CONSTRUCT, DESCRIBE)"
    )


def _rejected(exc: StoreRejected) -> AppError:
    if exc.status_code == 400:
        return InvalidQuery(exc.message)
    if exc.status_code == 413:
        return PayloadTooLarge(exc.message)
    # Anything else means the proxy and the store disagree (a wrong URL, say): not the client.
    log.warning("the triple store refused a query: %s", exc)
    return _unavailable(f"the triple store refused the request (HTTP {exc.status_code})")


SPARQL_ERRORS = (
    InvalidQuery,
    ReadOnlyEndpoint,
    NotAcceptable,
    PayloadTooLarge,
    UnsupportedMediaType,
    ServiceUnavailable,
    QueryTimeout,
    FederatedQueryRefused,
    TooManyQueries,
)
