from __future__ import annotations

from datetime import date, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from service.access.levels import LEVEL_NAMES
from service.jobs.models import Job, JobStatus


class JobFileOut(BaseModel):
    name: str
    media_type: str
    size_bytes: int
    sha256: str
    href: str
    visibility: str | None = Field(
        default=None, description="The file's own setting; null: as its job"
    )
    embargo_until: datetime | None = None
    access: str = Field(
        default="public",
        description="Who may see it now: public, restricted or private (its own or its job's)",
    )


class JobFilePatch(BaseModel):
    """Who may see one result file (a JSON merge patch); `inherit` or null: as its job."""

    model_config = ConfigDict(extra="forbid")

    visibility: Literal["public", "restricted", "private", "inherit"] | None = None
    embargo_until: date | None = None

    @model_validator(mode="after")
    def _says_something(self) -> JobFilePatch:
        if not self.model_fields_set:
            raise ValueError("the patch is empty: set visibility or embargo_until")
        return self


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
                    visibility=f.visibility,
                    embargo_until=f.embargo_until,
                    access=LEVEL_NAMES[f.access_level or 0],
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
