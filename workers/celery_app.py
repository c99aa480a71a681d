"""The Celery application. ``celery -A workers.celery_app worker`` (or ``heritage worker``).

Jobs live in the database; a message carries only a job id. The configuration is the API's
(``service.queue.create_celery``) plus the task modules.
"""

from __future__ import annotations

import os
import signal
import threading
import time

from celery.signals import worker_process_init, worker_ready

from service.queue import create_celery
from service.settings import get_settings

TASK_MODULES = [
    "workers.tasks.ingest",
    "workers.tasks.analysis",
    "workers.tasks.similarity",
    "workers.tasks.restoration",
    "workers.tasks.fabrication",
]

app = create_celery(get_settings(), include=TASK_MODULES)


@worker_process_init.connect
def _fresh_runtime_after_fork(**_: object) -> None:
    # A forked pool process must not share its parent's database connections.
    from workers.runtime import apply_memory_limit, runtime

    runtime.cache_clear()
    apply_memory_limit(get_settings().worker_memory_limit_gib)


@worker_ready.connect
def _stop_with_parent(**_: object) -> None:
    # A worker started by `heritage serve` exits when serve dies, even by SIGKILL.
    parent = os.environ.get("HERITAGE_PARENT_PID")
    if not parent:
        return

    def watch() -> None:
        while os.getppid() == int(parent):
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGTERM)
        # a warm shutdown can hang on a pool child that died mid-task (seen as a defunct
        # child and an orphaned worker); an unfinished job is re-run after its heartbeat stops
        time.sleep(30.0)
        os.kill(os.getpid(), signal.SIGKILL)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()
