from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel

from service.jobs.models import Job, JobStatus


class JobFileOut(BaseModel):
    name: str
    media_type: str
    size_bytes: int
    sha256: str
    href: str


class JobOut(BaseModel):
    id: str
    kind: str
    status: JobStatus
    progress: float
    message: str | None
    scan_id: str | None
    params: dict[str, Any]
    result: dict[str, Any] | None
    error: dict[str, Any] | None
    attempts: int
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    files: list[JobFileOut]
    links: dict[str, str]

    @classmethod
    def of(cls, job: Job) -> JobOut:
        links = {"self": f"/jobs/{job.id}"}
        if job.scan_id:
            links["scan"] = f"/scans/{job.scan_id}"
        return cls(
            id=job.id,
            kind=job.kind,
            status=JobStatus(job.status),
            progress=job.progress,
            message=job.message,
            scan_id=job.scan_id,
            params=job.params,
            result=job.result,
            error=job.error,
            attempts=job.attempts,
            created_at=job.created_at,
            started_at=job.started_at,
            finished_at=job.finished_at,
            files=[
                JobFileOut(
                    name=f.name,
                    media_type=f.media_type,
                    size_bytes=f.size_bytes,
                    sha256=f.sha256,
                    href=f"/jobs/{job.id}/files/{f.name}",
                )
                for f in job.files
            ],
            links=links,
        )


class JobPage(BaseModel):
    items: list[JobOut]
    total: int
    limit: int
    offset: int
