from __future__ import annotations

import io
from typing import Annotated, Any

from fastapi import APIRouter, Body, Header, Query, Request, Response, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session

from ontology.records import ObjectRecord
from service.deps import CuratorKey, ObjectsDep, SessionDep, SettingsDep
from service.errors import (
    Conflict,
    Forbidden,
    NotFound,
    PayloadTooLarge,
    PreconditionFailed,
    Unauthorized,
    problem_responses,
)
from service.graphs.repository import graphs_pushed
from service.linked_data import NEGOTIATED_RESPONSES, represent
from service.objects.importer import plan_import, run_import
from service.objects.schemas import ObjectOut, ObjectPage
from service.objects.service import InvalidRecord, Saved
from service.paging import Limit, Offset, link_pages

router = APIRouter(prefix="/objects", tags=["objects"])
WRITE_ERRORS = problem_responses(Unauthorized, Forbidden, InvalidRecord, Conflict)


def _etag(version: int) -> str:
    return f'W/"{version}"'


def _check_if_match(if_match: str | None, version: int) -> None:
    if if_match is not None and if_match.strip() not in ("*", _etag(version)):
        raise PreconditionFailed(
            f"the object is at version {version}; fetch it and retry", current_etag=_etag(version)
        )


def _saved(request: Request, session: Session, saved: Saved, status_code: int) -> JSONResponse:
    """After the commit, which pushed the graph (if the store was down the outbox replays
    it)."""
    synced = graphs_pushed(session)
    base = request.app.state.settings.base_iri
    body = ObjectOut.of(saved.obj, saved.record, base=base, rdf_synced=synced).as_json()
    return JSONResponse(
        body,
        status_code=status_code,
        headers={"Location": f"/objects/{saved.obj.id}", "ETag": _etag(saved.obj.version)},
    )


@router.post("", status_code=201, response_model=ObjectOut, responses=WRITE_ERRORS)
def create_object(
    record: ObjectRecord,
    request: Request,
    session: SessionDep,
    objects: ObjectsDep,
    _: CuratorKey,
) -> JSONResponse:
    """Describe a moulding, mould or buck. Terms are slugs of the vocabulary (`/vocabulary`)."""
    saved = objects.create(record)
    session.commit()
    return _saved(request, session, saved, 201)


@router.post(
    "/import",
    responses=problem_responses(Unauthorized, Forbidden, InvalidRecord),
    openapi_extra={
        "requestBody": {"required": True, "content": {"text/csv": {"schema": {"type": "string"}}}}
    },
)
async def import_objects(
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    _: CuratorKey,
    dry_run: bool = False,
) -> JSONResponse:
    """Import the collection spreadsheet (CSV; see `docs/import.md` for the columns). Every
    row is checked first; with any problem nothing is written and each is listed with its
    line. Rows already imported unchanged are skipped, so a failed import can be re-sent."""
    body = await request.body()
    if len(body) > settings.max_upload_bytes:
        raise PayloadTooLarge(f"the file is larger than {settings.max_upload_bytes} bytes")
    try:
        text = body.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InvalidRecord("the CSV must be UTF-8") from None
    plan = await run_in_threadpool(plan_import, session, io.StringIO(text, newline=""))
    if not plan.ok:
        raise InvalidRecord(
            f"{len(plan.problems)} problem(s); nothing was imported",
            problems=[p._asdict() for p in plan.problems],
        )
    summary: dict[str, Any] = {"to_import": len(plan.rows), "unchanged": plan.unchanged}
    if not dry_run and plan.rows:
        result = await run_in_threadpool(
            run_import, request.app.state.session_factory, request.app.state.graph_sync, plan
        )
        summary |= {"created": result.created, "graphs_pending": result.graphs_pending}
    return JSONResponse(summary, status_code=200 if dry_run or not plan.rows else 201)


@router.get("", response_model=ObjectPage)
def list_objects(
    request: Request,
    response: Response,
    objects: ObjectsDep,
    settings: SettingsDep,
    kind: str | None = None,
    accession: Annotated[
        str | None, Query(description="Only the object with this accession id (exact match)")
    ] = None,
    limit: Limit = 50,
    offset: Offset = 0,
) -> ObjectPage:
    """Objects, newest first; `kind` and `accession` narrow the list."""
    rows, total = objects.page(kind=kind, limit=limit, offset=offset, accession=accession)
    link_pages(request, response, limit=limit, offset=offset, total=total, returned=len(rows))
    return ObjectPage(
        items=[
            ObjectOut.of(o, record, base=settings.base_iri)
            for o, record in zip(rows, objects.shown_many(rows), strict=True)
        ],
        total=total,
        limit=limit,
        offset=offset,
    )


@router.get(
    "/{object_id}",
    response_model=ObjectOut,
    responses={**NEGOTIATED_RESPONSES, **problem_responses(NotFound)},
)
def get_object(
    object_id: str,
    request: Request,
    objects: ObjectsDep,
    settings: SettingsDep,
) -> Response:
    """The record as JSON, or its CIDOC-CRM graph as Turtle, JSON-LD, RDF/XML or N-Triples."""
    obj = objects.get(object_id)
    return represent(
        request,
        lambda: ObjectOut.of(obj, objects.shown(obj), base=settings.base_iri).as_json(),
        lambda: objects.graph(obj),
        headers={"ETag": _etag(obj.version)},
        page=f"/view/objects/{obj.id}",
    )


@router.put(
    "/{object_id}",
    response_model=ObjectOut,
    responses={**WRITE_ERRORS, **problem_responses(NotFound, PreconditionFailed)},
)
def replace_object(
    object_id: str,
    record: ObjectRecord,
    request: Request,
    session: SessionDep,
    objects: ObjectsDep,
    _: CuratorKey,
    if_match: Annotated[str | None, Header()] = None,
) -> JSONResponse:
    _check_if_match(if_match, objects.get(object_id).version)
    saved = objects.replace(object_id, record)
    session.commit()
    return _saved(request, session, saved, 200)


@router.patch(
    "/{object_id}",
    response_model=ObjectOut,
    responses={**WRITE_ERRORS, **problem_responses(NotFound, PreconditionFailed)},
    openapi_extra={
        "requestBody": {"content": {"application/merge-patch+json": {"schema": {"type": "object"}}}}
    },
)
def patch_object(
    object_id: str,
    request: Request,
    session: SessionDep,
    objects: ObjectsDep,
    _: CuratorKey,
    patch: Annotated[dict[str, Any], Body()],
    if_match: Annotated[str | None, Header()] = None,
) -> JSONResponse:
    """A JSON Merge Patch (RFC 7396) of the record: `null` removes a field."""
    _check_if_match(if_match, objects.get(object_id).version)
    saved = objects.patch(object_id, patch)
    session.commit()
    return _saved(request, session, saved, 200)


@router.delete(
    "/{object_id}",
    status_code=status.HTTP_204_NO_CONTENT,
    responses={**WRITE_ERRORS, **problem_responses(NotFound)},
)
def delete_object(
    object_id: str,
    session: SessionDep,
    objects: ObjectsDep,
    _: CuratorKey,
) -> Response:
    objects.delete(object_id)
    session.commit()  # and the graph's removal pushed
    return Response(status_code=status.HTTP_204_NO_CONTENT)
