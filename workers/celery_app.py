"""The Celery application. ``celery -A workers.celery_app worker`` (or ``heritage worker``).

Jobs live in the database; a message carries only a job id. Reliability settings follow
Celery's guide for long jobs: late acks, reject on a lost worker, prefetch 1, and a broker
visibility timeout above the longest job (checked by Settings).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

from celery import Celery
from celery.signals import worker_process_init, worker_ready
from kombu import Queue

from service.jobs.kinds import QUEUES
from service.settings import Settings, get_settings

TASK_MODULES = [
    "workers.tasks.ingest",
    "workers.tasks.analysis",
    "workers.tasks.similarity",
    "workers.tasks.motifs",
    "workers.tasks.fabrication",
]


ATOMIC_FILESYSTEM_TRANSPORT = "workers.filesystem_broker:Transport"


def create_celery(settings: Settings) -> Celery:
    if settings.result_backend_url.startswith("file://"):
        Path(settings.result_backend_url.removeprefix("file://")).mkdir(parents=True, exist_ok=True)
    # Jobs report through their rows; the result backend only carries the answers of the
    # fanned-out SIFT-flow alignments back to the API (tasks that set ignore_result=False).
    app = Celery(
        "heritage",
        broker=settings.broker_url,
        backend=settings.result_backend_url,
        include=TASK_MODULES,
    )
    transport_options: dict[str, object] = {
        "visibility_timeout": settings.broker_visibility_timeout_seconds,
    }
    if settings.uses_embedded_broker:
        # kombu's filesystem transport: one file per message under data/broker/, so queued
        # jobs survive a restart with no server to run. No broadcast, hence no remote control.
        queue_dir = settings.broker_dir / "queue"
        queue_dir.mkdir(parents=True, exist_ok=True)
        (settings.broker_dir / "control").mkdir(parents=True, exist_ok=True)
        app.conf.broker_transport = ATOMIC_FILESYSTEM_TRANSPORT  # whole messages only
        transport_options.update(
            data_folder_in=str(queue_dir),
            data_folder_out=str(queue_dir),
            control_folder=str(settings.broker_dir / "control"),
            polling_interval=0.2,
        )
    app.conf.update(
        broker_transport_options=transport_options,
        broker_connection_retry_on_startup=True,
        task_queues=[Queue(name) for name in QUEUES],
        task_default_queue=QUEUES[0],
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        task_ignore_result=True,
        result_expires=3600,
        task_time_limit=settings.job_time_limit_seconds,
        task_soft_time_limit=max(1, settings.job_time_limit_seconds - 60),
        worker_prefetch_multiplier=1,
        worker_enable_remote_control=not settings.uses_embedded_broker,
        worker_send_task_events=False,
        task_serializer="json",
        accept_content=["json"],
    )
    return app


app = create_celery(get_settings())


@worker_process_init.connect
def _fresh_runtime_after_fork(**_: object) -> None:
    # A forked pool process must not share its parent's database connections.
    from workers.runtime import runtime

    runtime.cache_clear()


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
