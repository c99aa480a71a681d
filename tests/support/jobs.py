"""A job kind for tests of the job machinery itself: it waits until a file appears.

Loaded into test workers with ``heritage worker --include tests.support.jobs``; it runs
through the same claim / heartbeat / fenced-finish path as every real job.
"""

from __future__ import annotations

import time
from pathlib import Path

from service.jobs.kinds import JobKind, register_kind
from workers.celery_app import app
from workers.runtime import JobContext, JobOutcome, run_job

WAIT_FOR_FILE = JobKind("test-wait", "heritage.test.wait_for_file", "test-wait")
register_kind(WAIT_FOR_FILE)


def wait_for_file(ctx: JobContext) -> JobOutcome:
    release = Path(ctx.params["release_file"])
    ctx.progress(0.1, "waiting for the release file")
    deadline = time.monotonic() + float(ctx.params.get("timeout", 120))
    while not release.exists():
        if time.monotonic() > deadline:
            return JobOutcome.failed("Timed out", f"{release} never appeared")
        time.sleep(0.05)
    payload = release.read_bytes()
    ctx.save_file("released.txt", payload, "text/plain")
    return JobOutcome.succeeded({"attempt": ctx.attempt, "bytes": len(payload)})


@app.task(name=WAIT_FOR_FILE.task, queue=WAIT_FOR_FILE.queue)
def wait_for_file_task(job_id: str) -> str | None:
    status = run_job(job_id, wait_for_file)
    return status.value if status else None


ALLOCATE = JobKind("test-allocate", "heritage.test.allocate", "test-wait")
register_kind(ALLOCATE)


def allocate(ctx: JobContext) -> JobOutcome:
    import numpy as np

    block = np.ones(int(float(ctx.params["gib"]) * 1024**3 / 8))
    return JobOutcome.succeeded({"bytes": int(block.nbytes)})


@app.task(name=ALLOCATE.task, queue=ALLOCATE.queue)
def allocate_task(job_id: str) -> str | None:
    status = run_job(job_id, allocate)
    return status.value if status else None


HOLD_GIL = JobKind("test-hold-gil", "heritage.test.hold_gil", "test-wait")
register_kind(HOLD_GIL)


def hold_gil(ctx: JobContext) -> JobOutcome:
    """One long C call that keeps the GIL (sorting millions of Python ints): no thread of
    this process runs meanwhile. Its result says when the call began and ended."""
    import time

    n = int(ctx.params.get("n", 6_000_000))
    numbers = [(i * 2_654_435_761) % n for i in range(n)]  # scattered: no run to exploit
    began = time.time()
    numbers.sort()  # one C call over Python ints: the GIL is held from start to end
    ended = time.time()
    return JobOutcome.succeeded({"began": began, "ended": ended})


@app.task(name=HOLD_GIL.task, queue=HOLD_GIL.queue)
def hold_gil_task(job_id: str) -> str | None:
    status = run_job(job_id, hold_gil)
    return status.value if status else None
