"""The API process's sweeper: what no request and no worker would do by itself.

Each pass releases ended embargoes, replays graph changes the store has not taken, and
republishes jobs no worker is running (never published, long queued, or with a dead worker),
so the broker may lose a message (a killed worker, a broker restart) and no job is lost.
"""

from __future__ import annotations

import logging
import threading

from fastapi import FastAPI

from service.access.inherit import release_embargoes
from service.graphs.repository import OutboxRepository, push_after_commit
from service.jobs.repository import JobRepository
from service.jobs.service import JobService

log = logging.getLogger(__name__)

OUTBOX_GRACE_SECONDS = 30.0  # a younger outbox entry is still being pushed by its writer
#: after a failed pass (a locked SQLite, a database or broker restarting) the next comes
#: sooner than the sweep interval: this, doubling up to the interval
FIRST_RETRY_SECONDS = 0.5
UNREACHABLE = "unreachable"


class JobSweeper(threading.Thread):
    def __init__(self, app: FastAPI) -> None:
        super().__init__(daemon=True, name="job-sweeper")
        self.app = app
        self.stopped = threading.Event()
        self.failures = 0  # passes failed in a row
        self.broker_run: str | None = None  # as last seen: an id, UNREACHABLE, None (on disk)

    def sweep_once(self) -> int:
        state = self.app.state
        with state.session_factory() as session:
            # embargoes that ended: the stored levels and the store's datasets follow
            push_after_commit(session, state.graph_sync)
            outbox = OutboxRepository(session)
            for kind, subject_id in release_embargoes(session):
                outbox.add(kind, subject_id)
            session.commit()
        state.graph_sync.replay(older_than_seconds=OUTBOX_GRACE_SECONDS, due_only=True)
        run = self._broker_run()
        with state.session_factory() as session:
            if run not in (None, UNREACHABLE) and self.broker_run not in (None, run):
                lost = JobRepository(session).unpublish_queued()
                log.warning(
                    "the broker is back with new queues: republishing %d queued job(s)", lost
                )
            due = JobService(session, None, state.settings).sweep()
            session.commit()
        self.broker_run = run  # once the republishing is committed: a failed pass retries it
        for job_id, kind in due:
            state.dispatcher.publish(job_id, kind)
        if due:
            log.info("republished %d job(s)", len(due))
        return len(due)

    def _broker_run(self) -> str | None:
        """The broker's run id (`JobDispatcher.broker_run`), UNREACHABLE when it cannot be
        reached. A new one, or one after an outage, means its queues may be lost: without
        this a queued job whose message went with a restarted Redis waited for
        `HERITAGE_JOB_REPUBLISH_SECONDS` (an hour)."""
        try:
            return self.app.state.dispatcher.broker_run()
        except Exception:
            return UNREACHABLE

    def next_wait(self) -> float:
        interval = float(self.app.state.settings.job_sweep_seconds)
        if not self.failures:
            return interval
        return min(interval, FIRST_RETRY_SECONDS * 2 ** (self.failures - 1))

    def run(self) -> None:
        while True:
            try:
                self.sweep_once()
                self.failures = 0
            except Exception:
                self.failures += 1
                log.warning(
                    "job sweep failed (%d in a row); retrying in %.1f s",
                    self.failures,
                    self.next_wait(),
                    exc_info=True,
                )
            if self.stopped.wait(self.next_wait()):
                return
