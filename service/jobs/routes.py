from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import FileResponse

from service.deps import BlobsDep, SessionDep, SettingsDep
from service.errors import NotFound, problem_responses
from service.jobs.models import JobStatus
from service.jobs.schemas import JobOut, JobPage
from service.jobs.service import JobService

router = APIRouter(prefix="/jobs", tags=["jobs"])


@router.get("", response_model=JobPage)
def list_jobs(
    session: SessionDep,
    settings: SettingsDep,
    scan_id: str | None = None,
    status: JobStatus | None = None,
    kind: str | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> JobPage:
    rows, total = JobService(session, None, settings).page(
        scan_id=scan_id, status=status, kind=kind, limit=limit, offset=offset
    )
    return JobPage(items=[JobOut.of(j) for j in rows], total=total, limit=limit, offset=offset)


@router.get("/{job_id}", response_model=JobOut, responses=problem_responses(NotFound))
def get_job(job_id: str, session: SessionDep, settings: SettingsDep) -> JobOut:
    return JobOut.of(JobService(session, None, settings).get(job_id))


@router.get(
    "/{job_id}/files/{name}", response_class=FileResponse, responses=problem_responses(NotFound)
)
def get_job_file(
    job_id: str, name: str, session: SessionDep, settings: SettingsDep, blobs: BlobsDep
) -> FileResponse:
    job_file = JobService(session, None, settings).file(job_id, name)
    path = blobs.path(job_file.sha256)
    if not path.is_file():
        raise NotFound(f"the blob of {name!r} is missing from the store")
    return FileResponse(path, media_type=job_file.media_type, filename=job_file.name)
