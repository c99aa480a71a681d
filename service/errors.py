"""A small exception hierarchy, mapped once to RFC 9457 ``application/problem+json``."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from sqlalchemy.exc import OperationalError
from sqlalchemy.exc import TimeoutError as SQLAlchemyTimeout
from starlette.exceptions import HTTPException as StarletteHTTPException

PROBLEM_MEDIA_TYPE = "application/problem+json"
PROBLEM_BASE = "https://heritage-repository.example/problems/"
log = logging.getLogger(__name__)


class AppError(Exception):
    """An error a client can act on. Subclasses fix the status and the problem type."""

    status = 400
    type_slug = "bad-request"
    title = "Bad request"

    def __init__(self, detail: str, **extensions: Any) -> None:
        super().__init__(detail)
        self.detail = detail
        self.extensions = extensions
        self.headers: dict[str, str] = {}


class Invalid(AppError):
    status, type_slug, title = 422, "invalid-input", "The input is not valid"


class Unprintable(Invalid):
    type_slug, title = "unprintable", "The order cannot be printed"


class InvalidMesh(Invalid):
    type_slug, title = "invalid-mesh", "The file is not a usable mesh"


class UnsupportedMediaType(AppError):
    status, type_slug, title = 415, "unsupported-format", "Unsupported file format"


class PayloadTooLarge(AppError):
    status, type_slug, title = 413, "payload-too-large", "The upload is too large"


class NotFound(AppError):
    status, type_slug, title = 404, "not-found", "Not found"


class NotAcceptable(AppError):
    status, type_slug, title = 406, "not-acceptable", "No acceptable representation"


class PreconditionFailed(AppError):
    status, type_slug, title = 412, "precondition-failed", "The resource has changed"


class Conflict(AppError):
    status, type_slug, title = 409, "conflict", "Conflict"


class Unauthorized(AppError):
    status, type_slug, title = 401, "unauthorized", "Authentication required"

    def __init__(self, detail: str, **extensions: Any) -> None:
        super().__init__(detail, **extensions)
        self.headers["WWW-Authenticate"] = 'Bearer realm="heritage"'


class Forbidden(AppError):
    status, type_slug, title = 403, "forbidden", "Not allowed for this key"


class TooManyRequests(AppError):
    status, type_slug, title = 429, "too-many-requests", "Too many requests at once"

    def __init__(self, detail: str, *, retry_after: int = 1, **extensions: Any) -> None:
        super().__init__(detail, **extensions)
        self.headers["Retry-After"] = str(retry_after)


class ServiceUnavailable(AppError):
    status, type_slug, title = 503, "unavailable", "A backing service is unavailable"


class StorageUnavailable(ServiceUnavailable):
    type_slug, title = "storage-unavailable", "The file store cannot be written"

    @classmethod
    def of(cls, exc: OSError) -> StorageUnavailable:
        """The refusal for a blob store that failed: the system's reason, never its paths."""
        reason = os.strerror(exc.errno) if exc.errno else type(exc).__name__
        error = cls(f"the file store cannot be written now ({reason}); nothing was kept, "
                    "try again later")  # fmt: skip
        error.headers["Retry-After"] = "30"
        return error


def problem(
    status: int, title: str, detail: str, *, type_slug: str, instance: str | None = None, **ext: Any
) -> dict[str, Any]:
    body: dict[str, Any] = {
        "type": PROBLEM_BASE + type_slug,
        "title": title,
        "status": status,
        "detail": detail,
    }
    if instance:
        body["instance"] = instance
    body.update(ext)
    return body


def problem_response(body: dict[str, Any], headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(
        body, status_code=body["status"], media_type=PROBLEM_MEDIA_TYPE, headers=headers
    )


def problem_responses(*errors: type[AppError]) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses=`` entries for the errors a route can return."""
    return {
        error.status: {
            "description": error.title,
            "content": {PROBLEM_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/Problem"}}},
        }
        for error in errors
    }


#: Renders a problem as a page for the pages' routes (they set ``request.state.page``).
HtmlProblem = Callable[[Request, dict[str, Any]], Response]


def install_problem_handlers(app: FastAPI, html: HtmlProblem | None = None) -> None:
    def respond(
        request: Request,
        body: dict[str, Any],
        headers: dict[str, str] | None = None,
        *,
        unrouted: bool = False,
    ) -> Response:
        # a page's error, or a browser navigating to an address no route serves
        navigating = unrouted and request.headers.get("accept", "").startswith("text/html")
        if html is not None and (getattr(request.state, "page", False) or navigating):
            shown = html(request, body)
            shown.headers.update(headers or {})
            return shown
        return problem_response(body, headers)

    @app.exception_handler(AppError)
    async def _app_error(request: Request, exc: AppError) -> Response:
        body = problem(
            exc.status,
            exc.title,
            exc.detail,
            type_slug=exc.type_slug,
            instance=request.url.path,
            **exc.extensions,
        )
        return respond(request, body, exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> Response:
        errors = [
            {"loc": list(e.get("loc", ())), "msg": e.get("msg", ""), "type": e.get("type", "")}
            for e in exc.errors()
        ]
        detail = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors)
        body = problem(
            422,
            "The request is not valid",
            detail,
            type_slug="invalid-input",
            instance=request.url.path,
            errors=errors,
        )
        return respond(request, body)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        slug = {404: "not-found", 405: "method-not-allowed"}.get(exc.status_code, "http-error")
        body = problem(
            exc.status_code,
            str(exc.detail),
            str(exc.detail),
            type_slug=slug,
            instance=request.url.path,
        )
        return respond(request, body, getattr(exc, "headers", None), unrouted=True)

    @app.exception_handler(SQLAlchemyTimeout)
    @app.exception_handler(OperationalError)
    async def _database_unavailable(request: Request, exc: Exception) -> Response:
        # Overload (no free connection) or a database that is down: retryable, not a bug.
        log.warning("database unavailable on %s %s: %s", request.method, request.url.path, exc)
        body = problem(
            503,
            ServiceUnavailable.title,
            "the database is busy or unreachable; retry shortly",
            type_slug=ServiceUnavailable.type_slug,
            instance=request.url.path,
        )
        return respond(request, body, {"Retry-After": "5"})

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> Response:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        body = problem(
            500,
            "Internal error",
            "The server failed; the error has been logged.",
            type_slug="internal-error",
            instance=request.url.path,
        )
        return respond(request, body)
