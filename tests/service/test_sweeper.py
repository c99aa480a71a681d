"""The sweeper's own failures are retried sooner than its interval."""

from __future__ import annotations

from fastapi import FastAPI

from service.settings import Settings
from service.sweeper import JobSweeper


def test_a_failed_pass_is_retried_sooner_doubling_up_to_the_interval() -> None:
    app = FastAPI()
    app.state.settings = Settings(job_sweep_seconds=15)
    sweeper = JobSweeper(app)
    waits = []
    for failures in range(8):
        sweeper.failures = failures
        waits.append(sweeper.next_wait())
    assert waits == [15, 0.5, 1, 2, 4, 8, 15, 15]
