"""How a task runs a job: claim it by compare-and-set, keep a heartbeat, record the outcome.

A task body is a plain function ``body(ctx) -> JobOutcome``; it changes rows through
``ctx.session`` and this module commits them together with the job's final status, fenced
by the attempt number, so a worker that lost its claim can never overwrite a newer attempt.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import timedelta
from functools import lru_cache
from pathlib import Path
from typing import Any

from sqlalchemy import event
from sqlalchemy.orm import Session, sessionmaker

from service.blobs import BlobStore
from service.db import make_engine, make_session_factory, utcnow
from service.jobs.dispatch import JobDispatcher
from service.jobs.models import Job, JobFile, JobStatus
from service.jobs.repository import JobRepository
from service.settings import Settings, get_settings
from workers.failpoints import failpoint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Runtime:
    settings: Settings
    sessions: sessionmaker[Session]
    blobs: BlobStore

    @property
    def dispatcher(self) -> JobDispatcher:
        from workers.celery_app import app

        return JobDispatcher(app, self.sessions)


@lru_cache
def runtime() -> Runtime:
    """This process's engine and blob store (rebuilt in each forked pool process)."""
    settings = get_settings()
    return Runtime(
        settings,
        make_session_factory(make_engine(settings.database_url)),
        BlobStore(settings.blob_root),
    )


@dataclass(frozen=True)
class JobOutcome:
    status: JobStatus
    result: dict[str, Any] | None = None
    error: dict[str, Any] | None = None
    message: str | None = None

    @classmethod
    def succeeded(cls, result: dict[str, Any], message: str = "done") -> JobOutcome:
        return cls(JobStatus.succeeded, result=result, message=message)

    @classmethod
    def failed(cls, title: str, detail: str) -> JobOutcome:
        return cls(JobStatus.failed, error={"title": title, "detail": detail}, message=title)


@dataclass
class JobContext:
    job_id: str
    kind: str
    scan_id: str | None
    params: dict[str, Any]
    attempt: int
    session: Session
    blobs: BlobStore
    _progress: Callable[[float, str], bool]
    settings: Settings
    dispatcher: JobDispatcher
    new_blobs: list[str] = field(default_factory=list)
    #: run once the job's outcome is committed (dropping an input a retry would still need)
    after_commit: list[Callable[[], None]] = field(default_factory=list)
    reports: int = 0

    def progress(self, fraction: float, message: str) -> None:
        """Report progress; raises `JobCancelled` once the job is no longer this attempt's
        (every report is where a cancelled job stops)."""
        self.reports += 1
        failpoint(self.kind, f"progress{self.reports}", self.attempt)
        if self.session.info.get("flushed") and self.session.get_bind().dialect.name == "sqlite":
            # this session holds SQLite's write lock: a heartbeat on another connection would
            # wait for it (up to the busy timeout) and could not be seen before commit anyway
            log.debug(
                "job %s: progress %r not reported while its writes are pending",
                self.job_id,
                message,
            )
            return
        if self._progress(min(max(fraction, 0.0), 1.0), message) is False:
            raise JobCancelled(f"job {self.job_id} was cancelled")

    def save_file(self, name: str, data: bytes | Path, media_type: str) -> str:
        """Store a result file of the job; returns its blob's SHA-256."""
        sha = self.blobs.put_file(data) if isinstance(data, Path) else self.blobs.put_bytes(data)
        self.new_blobs.append(sha)
        size = self.blobs.path(sha).stat().st_size
        self.session.add(
            JobFile(
                job_id=self.job_id, name=name, sha256=sha, size_bytes=size, media_type=media_type
            )
        )
        return sha

    def save_json(self, name: str, payload: dict[str, Any]) -> None:
        self.save_file(name, json.dumps(payload, indent=2).encode(), "application/json")

    def enqueue(
        self, kind: str, *, scan_id: str | None, params: dict[str, Any] | None = None
    ) -> Job:
        """A follow-up job, committed with this job's outcome and published only after it."""
        from service.jobs.service import JobService

        return JobService(self.session, self.dispatcher, self.settings).create(
            kind, scan_id=scan_id, params=params
        )


Body = Callable[[JobContext], JobOutcome]
FailureHook = Callable[[Session, Job, str], None]


class _Heartbeat:
    """The job's liveness, beaten by a forked child process every ``job_heartbeat_seconds``.

    A process, not a thread: a job that holds the GIL for a minute (a long C call such as a
    mesh simplification, a sort of millions of objects) starved a heartbeat thread, and the
    sweeper republished a job that was still running. The child has its own database
    engine, holds no lock of the job's, and stops by itself when the job's process dies
    (its parent changes), so a killed worker's job still goes stale. Progress messages are
    written by the job itself (`beat`), at its own pace.
    """

    def __init__(self, rt: Runtime, job_id: str, attempt: int) -> None:
        self.rt, self.job_id, self.attempt = rt, job_id, attempt
        self.pid: int | None = None

    def beat(self, progress: float | None = None, message: str | None = None) -> bool:
        """Write the job's progress; False when the job is no longer this attempt's to run
        (cancelled, its scan deleted, claimed again)."""
        try:
            with self.rt.sessions() as session:
                ours = JobRepository(session).heartbeat(
                    self.job_id, self.attempt, progress=progress, message=message
                )
                session.commit()
                return ours
        except Exception:  # a missed beat is not fatal; the next one may get through
            log.warning("heartbeat of job %s failed", self.job_id, exc_info=True)
            return True

    def start(self) -> None:
        parent = os.getpid()
        pid = os.fork()  # not multiprocessing: a Celery pool process may not have children
        if pid == 0:  # pragma: no cover  (the child; covered by its beats in the tests)
            code = 0
            try:
                _beat_until_orphaned(self.rt.settings, self.job_id, self.attempt, parent)
            except BaseException:
                code = 1
            os._exit(code)
        self.pid = pid

    def stop(self) -> None:
        if self.pid is None:
            return
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signal.SIGKILL)  # it holds nothing: no need to be gentle
        with contextlib.suppress(ChildProcessError):
            os.waitpid(self.pid, 0)
        self.pid = None


#: how long a cancelled job may take to notice at its next progress report before its
#: process is stopped
CANCEL_GRACE_SECONDS = 5.0


class JobCancelled(Exception):
    """The job was cancelled (or its scan deleted) while it ran."""


def _beat_until_orphaned(settings: Settings, job_id: str, attempt: int, parent: int) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the worker's handlers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    engine = make_engine(settings.database_url)  # its own: the parent's connections stay its
    sessions = make_session_factory(engine)
    while True:
        time.sleep(settings.job_heartbeat_seconds)
        if os.getppid() != parent:  # the job's process is gone: let the job go stale
            return
        try:
            with sessions() as session:
                if JobRepository(session).heartbeat(job_id, attempt):
                    session.commit()
                    continue
                job = session.get(Job, job_id)
        except Exception:  # the next beat may get through (a locked SQLite, a restart)
            log.warning("heartbeat of job %s failed", job_id, exc_info=True)
            continue
        if job is None or job.status == JobStatus.cancelled:
            # cancelled, or its scan deleted: the job stops at its next progress report; one
            # that reports none (a long C call) is stopped here, after a grace period
            time.sleep(CANCEL_GRACE_SECONDS)
            if os.getppid() == parent:
                log.warning("job %s was cancelled and still runs: stopping its process", job_id)
                os.kill(parent, signal.SIGKILL)
        return  # finished by the job, or claimed again by another attempt


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def apply_memory_limit(gib: float) -> None:
    """Limit this process's data segment (RLIMIT_DATA: heap and private mappings, which is
    where numpy's arrays live) to ``gib`` GiB, so an allocation past it raises MemoryError
    in the job instead of the kernel's OOM killer taking a process (or the host's database)
    down. ``0`` leaves the limit as it is. Only the soft limit is set."""
    if gib <= 0:
        return
    import resource

    _, hard = resource.getrlimit(resource.RLIMIT_DATA)
    wanted = int(gib * 1024**3)
    if hard != resource.RLIM_INFINITY:
        wanted = min(wanted, hard)
    resource.setrlimit(resource.RLIMIT_DATA, (wanted, hard))


def _out_of_memory(settings: Settings) -> str:
    limit = settings.worker_memory_limit_gib
    budget = f"the worker's limit of {limit:g} GiB" if limit > 0 else "the memory available"
    return (
        f"the job needed more than {budget} (HERITAGE_WORKER_MEMORY_LIMIT_GIB). A 10 M-triangle "
        "scan's analysis peaks at about 3.7 GiB; decimate the scan before uploading (e.g. "
        "quadric edge collapse in MeshLab), or give the workers a higher limit"
    )


def run_job(job_id: str, body: Body, *, on_failure: FailureHook | None = None) -> JobStatus | None:
    """Run ``body`` for the job if this worker wins the claim; returns the final status,
    or None when another worker has (or had) the job and this delivery is a no-op."""
    rt = runtime()
    claimed = _while_the_database_is_down(lambda: _claim(rt, job_id, on_failure))
    if claimed is None or isinstance(claimed, JobStatus):
        return claimed
    attempt, snapshot = claimed
    return _run_claimed(rt, job_id, attempt, snapshot, body, on_failure)


#: how long a delivery waits for an unreachable database before its claim (a restart, a
#: failover) rather than failing: a failed delivery is acknowledged, and its job would wait
#: for the sweeper's next republish of long-queued jobs (`HERITAGE_JOB_REPUBLISH_SECONDS`)
DATABASE_WAIT_SECONDS = (0.5, 1, 2, 4, 8, 15, 30, 30, 30)


def _while_the_database_is_down(call: Callable[[], Any]) -> Any:
    from sqlalchemy.exc import OperationalError

    for delay in (*DATABASE_WAIT_SECONDS, None):
        try:
            return call()
        except OperationalError:
            if delay is None:
                raise
            log.warning("the database is unreachable; claiming again in %s s", delay)
            time.sleep(delay)


def _claim(
    rt: Runtime, job_id: str, on_failure: FailureHook | None
) -> tuple[int, tuple[str, str | None, dict[str, Any]]] | JobStatus | None:
    """This worker's attempt number and the job's (kind, scan, params); or the job's status
    once its attempts ran out, or None when the delivery is a no-op."""
    settings = rt.settings
    stale_before = utcnow() - timedelta(seconds=settings.job_stale_seconds)
    with rt.sessions() as session:
        repo = JobRepository(session)
        attempt = repo.claim(job_id, worker=worker_name(), stale_before=stale_before)
        if attempt is None:
            detail = (
                f"no attempt finished after {settings.job_max_attempts} tries: "
                "the worker was lost or stopped each time"
            )
            if repo.give_up(job_id, stale_before=stale_before, detail=detail):
                job = repo.get(job_id)
                if on_failure is not None and job is not None:
                    on_failure(session, job, detail)
                session.commit()
                return JobStatus.failed
            session.rollback()
            log.info("job %s is not claimable (done, running elsewhere or deleted)", job_id)
            return None
        session.commit()
        job = repo.get(job_id)
        assert job is not None
        return attempt, (job.kind, job.scan_id, dict(job.params))


def _run_claimed(
    rt: Runtime,
    job_id: str,
    attempt: int,
    snapshot: tuple[str, str | None, dict[str, Any]],
    body: Body,
    on_failure: FailureHook | None,
) -> JobStatus | None:
    settings = rt.settings
    failpoint(snapshot[0], "claimed", attempt)

    heartbeat = _Heartbeat(rt, job_id, attempt)
    heartbeat.start()
    session = rt.sessions()
    event.listen(session, "after_flush", _mark_flushed)
    ctx = JobContext(
        job_id,
        snapshot[0],
        snapshot[1],
        snapshot[2],
        attempt,
        session,
        rt.blobs,
        lambda f, m: heartbeat.beat(f, m),
        settings,
        rt.dispatcher,
    )
    try:
        try:
            outcome = body(ctx)
            failpoint(snapshot[0], "saved", attempt)
        except JobCancelled:
            log.info("job %s (%s) was cancelled; its files are dropped", job_id, snapshot[0])
            session.rollback()
            _forget_blobs(rt, ctx.new_blobs)
            return JobStatus.cancelled
        except Exception as exc:
            if isinstance(exc, MemoryError):  # past the worker's limit: say what to do
                log.warning("job %s (%s) ran out of memory: %r", job_id, snapshot[0], exc)
                title, detail = "Not enough memory", _out_of_memory(settings)
            else:
                log.exception("job %s (%s) crashed", job_id, snapshot[0])
                title, detail = "The job crashed", f"{type(exc).__name__}: {exc}"
            session.rollback()
            _forget_blobs(rt, ctx.new_blobs)
            ctx.new_blobs.clear()
            if on_failure is not None:
                job = session.get(Job, job_id)
                if job is not None:
                    on_failure(session, job, detail)
            outcome = JobOutcome.failed(title, detail)
        recorded = JobRepository(session).finish(
            job_id,
            attempt,
            status=outcome.status,
            result=outcome.result,
            error=outcome.error,
            message=outcome.message,
        )
        if recorded:
            session.commit()
            failpoint(snapshot[0], "committed", attempt)
            for action in ctx.after_commit:
                action()
            return outcome.status
        log.warning("job %s attempt %d lost its claim; discarding its outcome", job_id, attempt)
        session.rollback()
        _forget_blobs(rt, ctx.new_blobs)
        return None
    finally:
        heartbeat.stop()
        session.close()


def _mark_flushed(session: Session, _context: object) -> None:
    session.info["flushed"] = True


def _forget_blobs(rt: Runtime, hashes: list[str]) -> None:
    """Delete blobs a discarded attempt wrote, unless a committed row uses them."""
    if not hashes:
        return
    from service.scans.repository import ScanRepository

    with rt.sessions() as session:
        in_use = ScanRepository(session).hashes_in_use(set(hashes))
    for sha in set(hashes) - in_use:
        rt.blobs.delete(sha)
