from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Request, Response
from fastapi.responses import FileResponse

from service.deps import AnyKey, BlobsDep, CuratorKey, JobsDep, SessionDep, SettingsDep
from service.errors import (
    Conflict,
    Forbidden,
    Invalid,
    NotAcceptable,
    NotFound,
    Unauthorized,
    problem_responses,
)
from service.graphs.build import derived_file_graph
from service.http_habits import cache_scope
from service.jobs.models import JobStatus
from service.jobs.schemas import JobFilePatch, JobOut, JobPage
from service.linked_data import NEGOTIATED_RESPONSES, RDF_FORMATS, rdf_response
from service.negotiation import negotiate
from service.paging import Limit, Offset, link_pages

router = APIRouter(prefix="/jobs", tags=["jobs"])


@router.get("", response_model=JobPage)
def list_jobs(
    request: Request,
    response: Response,
    jobs: JobsDep,
    scan_id: str | None = None,
    status: JobStatus | None = None,
    kind: str | None = None,
    limit: Limit = 50,
    offset: Offset = 0,
) -> JobPage:
    rows, total = jobs.page(scan_id=scan_id, status=status, kind=kind, limit=limit, offset=offset)
    link_pages(request, response, limit=limit, offset=offset, total=total, returned=len(rows))
    return JobPage(items=[JobOut.of(j) for j in rows], total=total, limit=limit, offset=offset)


@router.get("/{job_id}", response_model=JobOut, responses=problem_responses(NotFound))
def get_job(
    job_id: str,
    jobs: JobsDep,
) -> JobOut:
    return JobOut.of(jobs.get(job_id))


@router.post(
    "/{job_id}/cancel",
    response_model=JobOut,
    responses=problem_responses(Unauthorized, Forbidden, NotFound, Conflict),
)
def cancel_job(job_id: str, session: SessionDep, jobs: JobsDep, key: AnyKey) -> JobOut:
    """Stop the job: queued, it never starts; running, it stops within seconds and drops what
    it had written. Its requester's key or a curator's; a finished job is a 409."""
    job = jobs.cancel(job_id, key)
    session.commit()
    return JobOut.of(job)


@router.patch(
    "/{job_id}/files/{name}",
    response_model=JobOut,
    responses=problem_responses(Unauthorized, Forbidden, Invalid, NotFound),
)
def patch_job_file(
    job_id: str,
    name: str,
    session: SessionDep,
    jobs: JobsDep,
    _: CuratorKey,
    patch: Annotated[JobFilePatch, Body()],
) -> JobOut:
    """Who may see one result file: its own visibility (or embargo), stricter than its job's
    or not; `inherit` clears it. The scan's graph follows in each dataset."""
    jobs.set_file_access(job_id, name, patch)
    session.commit()  # and the scan's graphs pushed
    return JobOut.of(jobs.get(job_id))


@router.get(
    "/{job_id}/files/{name}",
    response_class=FileResponse,
    responses={**NEGOTIATED_RESPONSES, **problem_responses(NotFound)},
)
def get_job_file(
    job_id: str,
    name: str,
    request: Request,
    jobs: JobsDep,
    settings: SettingsDep,
    blobs: BlobsDep,
) -> Response:
    """The file; or, when `Accept` prefers RDF, its provenance (a CRMdig D9 Data Object made
    by a D3 Formal Derivation of the scan, with this software and version)."""
    job_file = jobs.file(job_id, name)
    offers = [job_file.media_type, *RDF_FORMATS]
    chosen = negotiate(request.headers.get("accept"), offers)
    if chosen is None:
        raise NotAcceptable(f"this resource is available as {', '.join(offers)}")
    if chosen != job_file.media_type:
        graph = derived_file_graph(settings.base_iri, job_file.job, job_file)
        return rdf_response(graph, chosen, request=request)
    path = blobs.path(job_file.sha256)
    if not path.is_file():
        raise NotFound(f"the blob of {name!r} is missing from the store")
    return FileResponse(
        path,
        media_type=job_file.media_type,
        filename=job_file.name,
        headers={**jobs.licence_headers(job_file), **cache_scope(job_file)},
    )
