from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.db import fetch_page
from service.jobs.kinds import SEARCH
from service.jobs.models import Job, JobFile, JobStatus
from service.scans.models import Scan


class ScanRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, scan: Scan) -> Scan:
        self.session.add(scan)
        self.session.flush()
        return scan

    def get(self, scan_id: str) -> Scan | None:
        return self.session.get(Scan, scan_id)

    def by_sha256(self, sha256: str) -> Scan | None:
        return self.session.scalar(select(Scan).where(Scan.sha256 == sha256))

    def page(
        self, *, status: str | None, fmt: str | None, limit: int, offset: int
    ) -> tuple[Sequence[Scan], int]:
        query = select(Scan)
        if status:
            query = query.where(Scan.status == status)
        if fmt:
            query = query.where(Scan.format == fmt)
        return fetch_page(
            self.session, query, Scan.created_at.desc(), Scan.id, limit=limit, offset=offset
        )

    def blob_hashes_of(self, scan: Scan) -> set[str]:
        """The scan's own blob and every result file of its jobs."""
        files = self.session.scalars(
            select(JobFile.sha256).join(Job, Job.id == JobFile.job_id).where(Job.scan_id == scan.id)
        )
        return {scan.sha256, *files}

    def hashes_in_use(self, hashes: set[str]) -> set[str]:
        if not hashes:
            return set()
        scans = self.session.scalars(select(Scan.sha256).where(Scan.sha256.in_(hashes)))
        files = self.session.scalars(select(JobFile.sha256).where(JobFile.sha256.in_(hashes)))
        return {*scans, *files}

    def live_search_meshes(self) -> set[str]:
        """The query meshes (`BlobStore.query_path` names) a search not yet ended will read."""
        unfinished = select(Job.params).where(
            Job.kind == SEARCH.name,
            Job.status.in_((JobStatus.queued, JobStatus.running)),
        )
        return {str(p["query_file"]) for p in self.session.scalars(unfinished) if "query_file" in p}

    def delete(self, scan: Scan) -> None:
        self.session.delete(scan)
        self.session.flush()
