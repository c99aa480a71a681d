"""The message queue as both sides configure it: broker, queues, reliability settings.

The API publishes job ids and the SIFT-flow fan-out by task name with the app this module
makes, so it never imports the worker package; ``workers.celery_app`` builds the same app
with its task modules. Reliability settings follow Celery's guide for long jobs: late acks,
reject on a lost worker, prefetch 1, and a broker visibility timeout above the longest job
(checked by Settings).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from celery import Celery
from kombu import Queue

from service.jobs.kinds import QUEUES
from service.settings import Settings

ATOMIC_FILESYSTEM_TRANSPORT = "service.filesystem_broker:Transport"


def create_celery(settings: Settings, *, include: Sequence[str] = ()) -> Celery:
    """The Celery app as the API sends with it (``include`` empty: it only publishes by task
    name) and as the workers run it (``workers.celery_app`` passes its task modules)."""
    if settings.result_backend_url.startswith("file://"):
        Path(settings.result_backend_url.removeprefix("file://")).mkdir(parents=True, exist_ok=True)
    # Jobs report through their rows; the result backend only carries the answers of the
    # fanned-out SIFT-flow alignments back to the API (tasks that set ignore_result=False).
    app = Celery(
        "heritage",
        broker=settings.broker_url,
        backend=settings.result_backend_url,
        include=list(include),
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
        # a killed pool process (the OOM killer, a crash) held its slot 10 s, Celery's default
        # wait for a result it might still send; outcomes are job rows, not results
        worker_lost_wait=1.0,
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
