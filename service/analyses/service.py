"""Which analysis of a scan answers a request, and queueing a new one."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.errors import Conflict, NotFound
from service.jobs.dispatch import JobDispatcher
from service.jobs.kinds import ANALYSIS
from service.jobs.models import Job, JobFile, JobStatus
from service.jobs.repository import JobRepository
from service.jobs.service import JobService
from service.scans.models import Scan, ScanStatus
from service.settings import Settings

#: The pictures and files a curator asks for by name, and the job file each one is.
PICTURES = {
    "views/best.png": "best-view.png",
    "saliency.png": "saliency.png",
    "thumbnail.png": "thumbnail.png",
    "preview.png": "preview.png",
    "saliency.ply": "saliency.ply",
    "web.glb": "web.glb",
}


class AnalysisService:
    def __init__(
        self, session: Session, settings: Settings, dispatcher: JobDispatcher | None = None
    ) -> None:
        self.session = session
        self.jobs = JobRepository(session)
        self.job_service = JobService(session, dispatcher, settings)

    def scan(self, scan_id: str) -> Scan:
        scan = self.session.get(Scan, scan_id)
        if scan is None:
            raise NotFound(f"no scan {scan_id}")
        return scan

    def latest(self, scan_id: str) -> tuple[Job | None, Job | None]:
        """(the latest succeeded analysis, the latest one if it is newer and not succeeded)."""
        self.scan(scan_id)
        done = self.jobs.latest_for_scan(scan_id, ANALYSIS.name, JobStatus.succeeded)
        newest = self.jobs.latest_for_scan(scan_id, ANALYSIS.name)
        pending = newest if newest is not None and newest is not done else None
        return done, pending

    def analysed(self, scan_ids: Iterable[str]) -> set[str]:
        """Which of these scans have a finished analysis (pictures to show) that the
        session's viewer may see."""
        wanted = sorted(set(scan_ids))
        if not wanted:
            return set()
        query = select(Job.scan_id).where(
            Job.scan_id.in_(wanted), Job.kind == ANALYSIS.name, Job.status == JobStatus.succeeded
        )
        return {scan_id for scan_id in self.session.scalars(query.distinct()) if scan_id}

    def file(self, scan_id: str, picture: str) -> JobFile:
        done, pending = self.latest(scan_id)
        if done is None:
            if pending is not None and pending.status in (JobStatus.queued, JobStatus.running):
                raise NotFound(
                    f"scan {scan_id} has not been analysed yet: analysis job {pending.id} is "
                    f"{pending.status} ({pending.progress:.0%}); try again when it has finished"
                )
            if pending is not None:
                raise NotFound(
                    f"the analysis of scan {scan_id} failed (job {pending.id}): "
                    f"{(pending.error or {}).get('detail', 'see the job')}"
                )
            raise NotFound(
                f"scan {scan_id} has no analysis; ask for one with POST /scans/{scan_id}/analyses"
            )
        name = PICTURES[picture]
        for job_file in done.files:
            if job_file.name == name:
                return job_file
        raise NotFound(f"the analysis job {done.id} has no {name}")

    def request(self, scan_id: str, params: dict[str, Any]) -> Job:
        """Queue an analysis (or return the one already waiting with the same options)."""
        scan = self.scan(scan_id)
        if scan.status != ScanStatus.ready:
            raise Conflict(
                f"scan {scan_id} is {scan.status}; only a scan whose ingest succeeded can be "
                "analysed"
            )
        _, pending = self.latest(scan_id)
        waiting = pending is not None and pending.status in (JobStatus.queued, JobStatus.running)
        if waiting and pending is not None and pending.params == params:
            return pending
        return self.job_service.create(ANALYSIS.name, scan_id=scan_id, params=params)
