"""Every query on jobs. Status changes are compare-and-set so concurrent workers cannot race."""

from __future__ import annotations

from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import ColumnElement, and_, func, or_, select, update
from sqlalchemy.orm import Session

from service.db import fetch_page, utcnow
from service.jobs.models import Job, JobFile, JobStatus


def _claimable(stale_before: datetime) -> ColumnElement[bool]:
    return or_(
        Job.status == JobStatus.queued,
        and_(Job.status == JobStatus.running, Job.heartbeat_at < stale_before),
    )


class JobRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, job: Job) -> Job:
        self.session.add(job)
        self.session.flush()
        return job

    def get(self, job_id: str) -> Job | None:
        return self.session.get(Job, job_id)

    def page(
        self, *, scan_id: str | None, status: str | None, kind: str | None, limit: int, offset: int
    ) -> tuple[Sequence[Job], int]:
        query = select(Job)
        if scan_id:
            query = query.where(Job.scan_id == scan_id)
        if status:
            query = query.where(Job.status == status)
        if kind:
            query = query.where(Job.kind == kind)
        return fetch_page(
            self.session, query, Job.created_at.desc(), Job.id, limit=limit, offset=offset
        )

    def latest_for_scan(self, scan_id: str, kind: str, status: str | None = None) -> Job | None:
        query = select(Job).where(Job.scan_id == scan_id, Job.kind == kind)
        if status is not None:
            query = query.where(Job.status == status)
        return self.session.scalar(query.order_by(Job.created_at.desc(), Job.id).limit(1))

    def claim(self, job_id: str, *, worker: str, stale_before: datetime) -> int | None:
        """Take the job if it is queued, or running with a dead heartbeat; returns the attempt."""
        now = utcnow()
        result = self.session.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempts < Job.max_attempts, _claimable(stale_before))
            .values(
                status=JobStatus.running,
                attempts=Job.attempts + 1,
                worker=worker,
                started_at=func.coalesce(Job.started_at, now),
                heartbeat_at=now,
                progress=0.0,
                message="started",
            )
            .execution_options(synchronize_session=False)
        )
        if result.rowcount != 1:  # type: ignore[attr-defined]
            return None
        return self.session.scalar(select(Job.attempts).where(Job.id == job_id))

    def give_up(self, job_id: str, *, stale_before: datetime, detail: str) -> bool:
        """Fail a job whose attempts are spent; True if this call did it."""
        result = self.session.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempts >= Job.max_attempts, _claimable(stale_before))
            .values(
                status=JobStatus.failed,
                finished_at=utcnow(),
                error={"title": "Gave up", "detail": detail},
            )
            .execution_options(synchronize_session=False)
        )
        return result.rowcount == 1  # type: ignore[attr-defined]

    def heartbeat(
        self,
        job_id: str,
        attempt: int,
        *,
        progress: float | None = None,
        message: str | None = None,
    ) -> bool:
        values: dict[str, object] = {"heartbeat_at": utcnow()}
        if progress is not None:
            values["progress"] = progress
        if message is not None:
            values["message"] = message
        result = self.session.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempts == attempt, Job.status == JobStatus.running)
            .values(**values)
            .execution_options(synchronize_session=False)
        )
        return result.rowcount == 1  # type: ignore[attr-defined]

    def finish(
        self,
        job_id: str,
        attempt: int,
        *,
        status: JobStatus,
        result: dict[str, object] | None = None,
        error: dict[str, object] | None = None,
        message: str | None = None,
    ) -> bool:
        """Record the outcome, fenced by the attempt number so a zombie cannot overwrite it."""
        done = self.session.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempts == attempt, Job.status == JobStatus.running)
            .values(
                status=status,
                result=result,
                error=error,
                finished_at=utcnow(),
                heartbeat_at=utcnow(),
                message=message,
                progress=1.0 if status == JobStatus.succeeded else Job.progress,
            )
            .execution_options(synchronize_session=False)
        )
        return done.rowcount == 1  # type: ignore[attr-defined]

    def add_file(self, job_file: JobFile) -> None:
        self.session.add(job_file)

    def unpublish_queued(self) -> int:
        """Mark every queued job as never published (its message is gone with the broker's
        queues), so the next sweep publishes it again."""
        result = self.session.execute(
            update(Job).where(Job.status == JobStatus.queued).values(published_at=None)
        )
        return int(result.rowcount)  # type: ignore[attr-defined]

    def to_republish(
        self, *, stale_before: datetime, republish_before: datetime, limit: int = 500
    ) -> Sequence[Job]:
        """Jobs nobody is running: never published, published long ago, or with a dead worker."""
        return self.session.scalars(
            select(Job)
            .where(
                or_(
                    and_(
                        Job.status == JobStatus.queued,
                        or_(Job.published_at.is_(None), Job.published_at < republish_before),
                    ),
                    and_(
                        Job.status == JobStatus.running,
                        Job.heartbeat_at < stale_before,
                        # once per stale period: a dead job's messages would pile up behind
                        # a busy worker, one every sweep
                        or_(Job.published_at.is_(None), Job.published_at < stale_before),
                    ),
                )
            )
            .order_by(Job.created_at)
            .limit(limit)
        ).all()
