from __future__ import annotations

from collections.abc import Sequence
from datetime import timedelta
from typing import Any

from sqlalchemy.orm import Session

from service.access.gate import viewer_of
from service.access.levels import embargo_end
from service.db import utcnow
from service.errors import Conflict, Forbidden, Invalid, NotFound
from service.graphs.kinds import SCAN
from service.graphs.repository import OutboxRepository
from service.jobs.dispatch import JobDispatcher
from service.jobs.kinds import INGEST, JOB_KINDS
from service.jobs.models import Job, JobFile, JobStatus
from service.jobs.repository import JobRepository
from service.jobs.schemas import JobFilePatch
from service.keys.models import ApiKey
from service.keys.permissions import Permission, role_allows
from service.rights import licence_headers, rights_of_scan
from service.scans.models import Scan, ScanStatus
from service.settings import Settings


class JobService:
    def __init__(
        self, session: Session, dispatcher: JobDispatcher | None, settings: Settings
    ) -> None:
        self.session = session
        self.jobs = JobRepository(session)
        self.dispatcher = dispatcher
        self.settings = settings

    def create(
        self, kind: str, *, scan_id: str | None = None, params: dict[str, Any] | None = None
    ) -> Job:
        """A queued job; it is published to the broker only once the caller commits."""
        if kind not in JOB_KINDS:
            raise ValueError(f"unknown job kind {kind!r}")
        viewer = viewer_of(self.session)
        owner = viewer.key_id if viewer is not None and JOB_KINDS[kind].owned_by_requester else None
        job = self.jobs.add(
            Job(
                kind=kind,
                scan_id=scan_id,
                params=params or {},
                max_attempts=self.settings.job_max_attempts,
                owner_key_id=owner,  # the requester's, for a kind that is theirs
            )
        )
        if self.dispatcher is not None:
            self.dispatcher.publish_after_commit(self.session, job)
        return job

    def get(self, job_id: str) -> Job:
        job = self.jobs.get(job_id)
        if job is None:
            raise NotFound(f"no job {job_id}")
        return job

    def file(self, job_id: str, name: str) -> JobFile:
        job = self.get(job_id)
        for job_file in job.files:
            if job_file.name == name:
                return job_file
        raise NotFound(f"job {job_id} has no result file {name!r}")

    def cancel(self, job_id: str, key: ApiKey) -> Job:
        """Stop a job: a queued one never starts; a running one stops at its next progress
        report (or its process is stopped by its heartbeat, seconds later), and what it had
        written is dropped. Its requester's key, or a curator's."""
        job = self.get(job_id)  # a job one may not see is a 404
        if job.owner_key_id != key.id and not role_allows(key.role, Permission.write_collection):
            raise Forbidden("only the key that asked for this job, or a curator, may cancel it")
        if job.status not in (JobStatus.queued, JobStatus.running):
            raise Conflict(f"job {job_id} is {job.status}: there is nothing to stop")
        job.status, job.finished_at = JobStatus.cancelled, utcnow()
        job.message = f"cancelled by a {key.role} key"
        scan = self.session.get(Scan, job.scan_id) if job.scan_id else None
        if job.kind == INGEST.name and scan is not None and scan.status == ScanStatus.pending:
            scan.status, scan.reason = ScanStatus.failed, "its ingest was cancelled: re-run it"
        return job

    def set_file_access(self, job_id: str, name: str, patch: JobFilePatch) -> JobFile:
        job_file = self.file(job_id, name)
        given = patch.model_fields_set
        if "visibility" in given:
            inherit = patch.visibility in (None, "inherit")
            job_file.visibility = None if inherit else patch.visibility
        if "embargo_until" in given:
            job_file.embargo_until = embargo_end(patch.embargo_until)
        if job_file.embargo_until is not None and job_file.visibility in (None, "public"):
            raise Invalid("an embargo needs the file's visibility restricted or private")
        self.session.flush()  # its access is derived before the flush (service.access)
        if job_file.job.scan_id is not None:
            OutboxRepository(self.session).add(SCAN, job_file.job.scan_id)
        return job_file

    def licence_headers(self, job_file: JobFile) -> dict[str, str]:
        """A derived file comes under its scan's licence (a search's query has none)."""
        scan = self.session.get(Scan, job_file.job.scan_id) if job_file.job.scan_id else None
        return licence_headers(rights_of_scan(self.session, scan)) if scan else {}

    def page(
        self,
        *,
        scan_id: str | None = None,
        status: str | None = None,
        kind: str | None = None,
        limit: int = 50,
        offset: int = 0,
    ) -> tuple[Sequence[Job], int]:
        return self.jobs.page(scan_id=scan_id, status=status, kind=kind, limit=limit, offset=offset)

    def sweep(self) -> list[tuple[str, str]]:
        """Mark for republishing every job that no worker is running; the caller commits,
        then publishes the returned (job id, kind) pairs."""
        now = utcnow()
        due = self.jobs.to_republish(
            stale_before=now - timedelta(seconds=self.settings.job_stale_seconds),
            republish_before=now - timedelta(seconds=self.settings.job_republish_seconds),
        )
        for job in due:
            job.published_at = now
        return [(job.id, job.kind) for job in due]
