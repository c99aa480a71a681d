"""The job machinery with real worker processes: claim, heartbeat, recovery, fencing."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path

from fastapi.testclient import TestClient

from service.db import utcnow
from service.jobs.models import Job, JobStatus
from service.jobs.repository import JobRepository
from service.jobs.service import JobService
from tests.support.jobs import WAIT_FOR_FILE
from tests.support.serve import wait_for


def _create_wait_job(client: TestClient, release: Path, **params: object) -> str:
    state = client.app.state  # type: ignore[attr-defined]
    with state.session_factory() as session:
        job = JobService(session, state.dispatcher, state.settings).create(
            WAIT_FOR_FILE.name, params={"release_file": str(release), **params}
        )
        session.commit()  # the message goes out only now
        return job.id


def _job(client: TestClient, job_id: str) -> dict:  # type: ignore[type-arg]
    response = client.get(f"/jobs/{job_id}")
    assert response.status_code == 200
    return response.json()


def test_job_runs_on_a_real_worker_and_its_file_downloads(client, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    start_worker(WAIT_FOR_FILE.queue)
    release = tmp_path / "release"
    job_id = _create_wait_job(client, release)
    wait_for(
        lambda: _job(client, job_id)["message"] == "waiting for the release file",
        what="progress message",
    )
    running = _job(client, job_id)
    assert running["status"] == "running" and running["started_at"]
    release.write_bytes(b"hello plaster")
    wait_for(lambda: _job(client, job_id)["status"] == "succeeded", what="succeeded")
    done = _job(client, job_id)
    assert done["progress"] == 1.0 and done["result"] == {"attempt": 1, "bytes": 13}
    [file] = done["files"]
    download = client.get(file["href"])
    assert download.status_code == 200 and download.content == b"hello plaster"


def test_a_killed_worker_does_not_lose_its_job(client, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    first = start_worker(WAIT_FOR_FILE.queue)
    release = tmp_path / "release"
    job_id = _create_wait_job(client, release)
    wait_for(lambda: _job(client, job_id)["status"] == "running", what="first claim")
    first.kill()  # SIGKILL mid-job: nothing is acked, nothing is cleaned up

    start_worker(WAIT_FOR_FILE.queue)
    sweeper = client.app.state.sweeper  # type: ignore[attr-defined]
    # The dead worker's heartbeat goes stale, the sweeper republishes, the new worker claims.
    wait_for(lambda: sweeper.sweep_once() >= 1, timeout=30, interval=0.5, what="stale job swept")
    wait_for(lambda: _job(client, job_id)["attempts"] == 2, what="second claim")
    release.write_bytes(b"x")
    wait_for(lambda: _job(client, job_id)["status"] == "succeeded", what="succeeded")
    assert _job(client, job_id)["result"] == {"attempt": 2, "bytes": 1}


def test_a_duplicate_delivery_is_a_no_op(client, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    start_worker(WAIT_FOR_FILE.queue)
    release = tmp_path / "release"
    release.write_bytes(b"once")
    job_id = _create_wait_job(client, release)
    wait_for(lambda: _job(client, job_id)["status"] == "succeeded", what="succeeded")
    client.app.state.dispatcher.publish(job_id, WAIT_FOR_FILE.name)  # type: ignore[attr-defined]
    client.app.state.dispatcher.publish(job_id, WAIT_FOR_FILE.name)  # type: ignore[attr-defined]
    # A second job proves the worker has consumed the duplicates (one queue, one process).
    marker = _create_wait_job(client, release)
    wait_for(lambda: _job(client, marker)["status"] == "succeeded", what="marker job")
    done = _job(client, job_id)
    assert done["attempts"] == 1 and len(done["files"]) == 1


def test_claim_is_compare_and_set(session_factory) -> None:  # type: ignore[no-untyped-def]
    with session_factory() as session:
        job = JobRepository(session).add(Job(kind=WAIT_FOR_FILE.name, max_attempts=2))
        session.commit()
        repo = JobRepository(session)
        fresh = utcnow() - timedelta(seconds=60)
        assert repo.claim(job.id, worker="a", stale_before=fresh) == 1
        assert repo.claim(job.id, worker="b", stale_before=fresh) is None  # a is alive
        # a's heartbeat is older than the stale cut-off: b may take over, and a is fenced out
        assert repo.claim(job.id, worker="b", stale_before=utcnow() + timedelta(seconds=1)) == 2
        assert not repo.finish(job.id, 1, status=JobStatus.succeeded)
        assert repo.finish(job.id, 2, status=JobStatus.succeeded)
        # attempts are spent once max_attempts is reached
        job2 = repo.add(Job(kind=WAIT_FOR_FILE.name, max_attempts=1))
        assert repo.claim(job2.id, worker="a", stale_before=fresh) == 1
        later = utcnow() + timedelta(seconds=1)
        assert repo.claim(job2.id, worker="b", stale_before=later) is None
        assert repo.give_up(job2.id, stale_before=later, detail="lost")
        session.commit()
        session.expire_all()
        assert session.get(Job, job2.id).status == JobStatus.failed  # type: ignore[union-attr]


def test_nothing_is_published_before_commit_or_after_rollback(client, tmp_path) -> None:  # type: ignore[no-untyped-def]
    state = client.app.state  # type: ignore[attr-defined]
    published: list[str] = []
    original = state.dispatcher.publish
    state.dispatcher.publish = lambda job_id, kind: published.append(job_id) or True
    try:
        with state.session_factory() as session:
            job = JobService(session, state.dispatcher, state.settings).create(
                WAIT_FOR_FILE.name, params={"release_file": str(tmp_path / "r")}
            )
            session.flush()
            assert published == []
            session.rollback()
        assert published == []
        with state.session_factory() as session:
            job = JobService(session, state.dispatcher, state.settings).create(
                WAIT_FOR_FILE.name, params={"release_file": str(tmp_path / "r")}
            )
            assert published == []
            session.commit()
        assert published == [job.id]
    finally:
        state.dispatcher.publish = original


def test_unpublished_jobs_are_swept(client, tmp_path) -> None:  # type: ignore[no-untyped-def]
    state = client.app.state  # type: ignore[attr-defined]
    with state.session_factory() as session:
        job = JobService(session, None, state.settings).create(
            WAIT_FOR_FILE.name, params={"release_file": str(tmp_path / "r")}
        )
        session.commit()  # no dispatcher: as if the broker had been down
        job_id = job.id
    assert state.sweeper.sweep_once() == 1
    assert state.sweeper.sweep_once() == 0  # published now; not again until it goes stale
    with state.session_factory() as session:
        assert session.get(Job, job_id).published_at is not None  # type: ignore[union-attr]


def test_a_job_past_the_memory_limit_fails_with_a_reason_and_the_worker_goes_on(
    client, start_worker, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    from tests.support.jobs import ALLOCATE

    start_worker(WAIT_FOR_FILE.queue)  # the allocate kind shares the queue
    state = client.app.state  # type: ignore[attr-defined]
    limit = state.settings.worker_memory_limit_gib
    assert limit > 0
    ids = {}
    with state.session_factory() as session:
        jobs = JobService(session, state.dispatcher, state.settings)
        for name, gib in (("too big", limit + 2), ("small", 0.05)):
            ids[name] = jobs.create(ALLOCATE.name, params={"gib": gib}).id
        session.commit()
    wait_for(lambda: _job(client, ids["small"])["status"] == "succeeded", what="small one")
    # the embedded broker does not promise the order the two were queued in
    finished = ("failed", "succeeded")
    wait_for(lambda: _job(client, ids["too big"])["status"] in finished, what="the big one")
    failed = _job(client, ids["too big"])
    assert failed["status"] == "failed", failed
    assert failed["error"]["title"] == "Not enough memory"
    assert "HERITAGE_WORKER_MEMORY_LIMIT_GIB" in failed["error"]["detail"]
    # the same worker process is still there for the next job
    release = tmp_path / "release"
    release.write_bytes(b"ok")
    job_id = _create_wait_job(client, release)
    wait_for(lambda: _job(client, job_id)["status"] == "succeeded", what="the next job")


def test_the_heartbeat_holds_while_the_job_holds_the_gil(client, start_worker) -> None:  # type: ignore[no-untyped-def]
    """A job in one long C call (a sort holding the GIL, as a mesh simplification does) keeps
    beating: the heartbeat is a process of its own, so beats land inside the call; a thread
    of the job's process could not run until it ended."""
    from tests.support.jobs import HOLD_GIL

    start_worker(HOLD_GIL.queue)
    state = client.app.state  # type: ignore[attr-defined]
    with state.session_factory() as session:
        job = JobService(session, state.dispatcher, state.settings).create(
            HOLD_GIL.name, params={"n": 15_000_000}
        )
        session.commit()
        job_id = job.id
    beats: set[float] = set()

    def finished() -> dict | None:  # type: ignore[type-arg]
        body = _job(client, job_id)
        with state.session_factory() as session:
            row = session.get(Job, job_id)
            if row is not None and row.heartbeat_at is not None:
                beats.add(row.heartbeat_at.timestamp())
        return body if body["status"] in ("succeeded", "failed") else None

    done = wait_for(finished, timeout=180, interval=0.05, what="the GIL-holding job")
    assert done["status"] == "succeeded", done  # type: ignore[index]
    began, ended = done["result"]["began"], done["result"]["ended"]  # type: ignore[index]
    inside = [t for t in beats if began + 0.1 < t < ended - 0.1]
    assert ended - began > 1.5, "the sort was too short to tell"
    assert len(inside) >= 2, (sorted(beats), began, ended)
    assert done["attempts"] == 1  # type: ignore[index]


def test_a_cancelled_job_stops_and_keeps_nothing(client, auth, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Cancelled while it runs a step that reports no progress (it waits for a file), the
    job's process is stopped by its heartbeat within seconds: the job stays cancelled, saves
    nothing, and the worker takes the next job."""
    start_worker(WAIT_FOR_FILE.queue)
    release = tmp_path / "release"
    job_id = _create_wait_job(client, release)
    wait_for(lambda: _job(client, job_id)["status"] == "running", timeout=60, what="start")
    # not the researcher's job (the service's own, seen by anyone): only a curator may stop it
    assert client.post(f"/jobs/{job_id}/cancel", headers=auth("researcher")).status_code == 403
    cancelled = client.post(f"/jobs/{job_id}/cancel", headers=auth("curator"))
    assert cancelled.status_code == 200, cancelled.text
    assert cancelled.json()["status"] == "cancelled"
    again = client.post(f"/jobs/{job_id}/cancel", headers=auth("curator"))
    assert again.status_code == 409
    # the worker process that ran it is stopped: releasing the file now saves nothing
    state = client.app.state  # type: ignore[attr-defined]

    def stopped() -> bool:
        with state.session_factory() as session:
            return session.get(Job, job_id).heartbeat_at < utcnow() - timedelta(seconds=2)  # type: ignore[union-attr]

    wait_for(stopped, timeout=30, what="the cancelled job's process to stop")
    release.write_text("late")
    follow_up = _create_wait_job(client, tmp_path / "next")
    (tmp_path / "next").write_text("go")
    wait_for(lambda: _job(client, follow_up)["status"] == "succeeded", timeout=90, what="next")
    job = _job(client, job_id)
    assert job["status"] == "cancelled" and job["files"] == []


def test_a_queued_job_cancelled_never_starts(client, auth, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    release = tmp_path / "release"
    release.write_text("ready")
    job_id = _create_wait_job(client, release)  # no worker yet: it stays queued
    assert client.post(f"/jobs/{job_id}/cancel", headers=auth("curator")).status_code == 200
    start_worker(WAIT_FOR_FILE.queue)
    marker = _create_wait_job(client, release)  # runs after the cancelled one's message
    wait_for(lambda: _job(client, marker)["status"] == "succeeded", timeout=90, what="marker")
    job = _job(client, job_id)
    assert job["status"] == "cancelled" and job["attempts"] == 0 and job["files"] == []


def test_deleting_a_scan_stops_its_running_job(client, auth, start_worker, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import io

    from tests.service.test_visibility import ply_bytes

    start_worker(WAIT_FOR_FILE.queue)  # no ingest worker: the scan stays pending
    scan = client.post(
        "/scans",
        headers=auth("curator"),
        files={"file": ("box.ply", io.BytesIO(ply_bytes(6.0)), "model/ply")},
    ).json()
    release = tmp_path / "release"
    state = client.app.state  # type: ignore[attr-defined]
    with state.session_factory() as session:
        job = JobService(session, state.dispatcher, state.settings).create(
            WAIT_FOR_FILE.name, scan_id=scan["id"], params={"release_file": str(release)}
        )
        session.commit()
        job_id = job.id
    wait_for(lambda: _job(client, job_id)["status"] == "running", timeout=60, what="start")
    assert client.delete(f"/scans/{scan['id']}", headers=auth("curator")).status_code == 204
    assert client.get(f"/jobs/{job_id}").status_code == 404
    # its process is stopped within the grace: the worker then runs the next job, and the
    # deleted job, released late, writes nothing
    follow_up = _create_wait_job(client, tmp_path / "next")
    (tmp_path / "next").write_text("go")
    wait_for(lambda: _job(client, follow_up)["status"] == "succeeded", timeout=90, what="next")
    release.write_text("late-bytes")
    blobs = [p.read_bytes() for p in state.settings.blob_root.rglob("*") if p.is_file()]
    assert b"late-bytes" not in blobs
