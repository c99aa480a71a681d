"""Hand committed jobs to the broker."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from sqlalchemy import update
from sqlalchemy.orm import Session, sessionmaker

from service.db import utcnow
from service.jobs.kinds import JOB_KINDS
from service.jobs.models import Job

if TYPE_CHECKING:
    from celery import Celery

log = logging.getLogger(__name__)


class JobDispatcher:
    """Publishes job ids. The job row is the truth; a message only says 'look at job X'.

    A lost or duplicated message is harmless: the sweeper republishes jobs nobody runs, and
    a worker claims a job by compare-and-set, so a second delivery is a no-op.
    """

    def __init__(self, celery: Celery, session_factory: sessionmaker[Session]) -> None:
        self.celery = celery
        self.session_factory = session_factory

    def broker_run(self) -> str | None:
        """The id of the broker's current run, where a restart loses the queues: Redis keeps
        them in memory (without persistence, as here and in docker-compose), and its
        ``run_id`` is new at every start. None for a broker that keeps its messages on disk
        (the embedded filesystem broker). Raises when the broker cannot be reached."""
        url = str(self.celery.conf.broker_url or "")
        if not url.startswith(("redis://", "rediss://")):
            return None
        import redis

        client = redis.Redis.from_url(url, socket_timeout=2, socket_connect_timeout=2)
        try:
            return str(client.info("server")["run_id"])
        finally:
            client.close()

    def publish(self, job_id: str, kind: str) -> bool:
        job_kind = JOB_KINDS[kind]
        try:
            self.celery.send_task(
                job_kind.task,
                args=[job_id],
                queue=job_kind.queue,
                retry=True,
                retry_policy={"max_retries": 2},
            )
        except Exception:
            log.warning("could not publish job %s; the sweeper will retry", job_id, exc_info=True)
            with self.session_factory() as session:
                session.execute(update(Job).where(Job.id == job_id).values(published_at=None))
                session.commit()
            return False
        return True

    def publish_after_commit(self, session: Session, job: Job) -> None:
        from service.db import after_commit

        job.published_at = utcnow()
        job_id, kind = job.id, job.kind
        after_commit(session, lambda: self.publish(job_id, kind))
