"""SIGKILL of the process running a job, at each stage of each kind of job, on both stacks.

A real worker runs with failpoints armed (`workers.failpoints`): every job of every kind dies
on its first attempts at, in turn, its claim, its second progress report (mid-work), the
moment its files are written but not committed, and the moment its outcome is committed but
not acknowledged. The sweeper (its thread, as in `heritage serve`) finds each dead attempt and
republishes it. Every job must end succeeded, once, and the collection must then pass the
consistency check: no row without its file, no job unfinished, every graph in every dataset as
the rows say; what the kills left (a dead attempt's files) is collectable, and gone after
`heritage blobs gc`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.settings import Settings
from synthetic import MouldingSpec, generate_moulding
from tests.reliability.support import assert_consistent
from tests.service.test_scans import upload
from tests.support.serve import wait_for
from workers.failpoints import VARIABLE

Auth = Callable[[str], dict[str, str]]
KINDS = ("ingest", "analysis", "search", "segmentation", "enhancement", "fabrication")
#: attempt n of every job dies at the n-th point (every kind reports progress at least twice:
#: the second report is mid-work, after the first stage's results);
#: the last attempt's outcome is committed before it dies, so each job runs len(POINTS) times
POINTS = ("claimed", "progress2", "saved", "committed")
#: a dead attempt is found in about a second (the suite's usual timings take 2.5)
QUICK = {"JOB_HEARTBEAT_SECONDS": "0.2", "JOB_STALE_SECONDS": "0.8", "JOB_SWEEP_SECONDS": "0.2"}
FIRED = re.compile(r"failpoint (\w+):(\w+)@(\d+): killing this process")


@pytest.fixture
def sweeping_client(settings: Settings) -> Iterator[TestClient]:
    """The API with its sweeper running, and room for every attempt the walk needs."""
    changes = {
        "job_max_attempts": len(POINTS) + 1,
        **{k.lower(): float(v) for k, v in QUICK.items()},
    }
    app = create_app(settings.model_copy(update=changes), sweep_jobs=True)
    with TestClient(app) as client:
        yield client


def _job(client: TestClient, job_id: str, key: dict[str, str]) -> dict[str, Any]:
    response = client.get(f"/jobs/{job_id}", headers=key)
    assert response.status_code == 200, response.text
    return response.json()  # type: ignore[no-any-return]


def _ended(client: TestClient, job_id: str, key: dict[str, str]) -> dict[str, Any]:
    def ended() -> dict[str, Any] | None:
        job = _job(client, job_id, key)
        return job if job["status"] not in ("queued", "running") else None

    return wait_for(ended, timeout=240, interval=0.3, what=f"job {job_id}")  # type: ignore[return-value]


@pytest.mark.slow
def test_every_job_survives_a_kill_at_every_stage(  # type: ignore[no-untyped-def]
    sweeping_client: TestClient, auth: Auth, start_worker, settings: Settings, tmp_path: Path
) -> None:
    client = sweeping_client
    armed = ",".join(f"{k}:{p}@{n}" for k in KINDS for n, p in enumerate(POINTS, start=1))
    worker = start_worker(
        "ingest,analysis,fabrication,similarity",
        concurrency=2,  # one job runs while another waits for its dead attempt to go stale
        **{VARIABLE: armed, "HERITAGE_ANALYSIS_VIEWPOINTS": "24"},
        **{f"HERITAGE_{name}": value for name, value in QUICK.items()},
    )
    curator = auth("curator")
    mesh = generate_moulding(
        MouldingSpec(pattern="egg-and-dart", period_mm=40, repeats=4, target_vertices=6_000, seed=5)
    ).save(tmp_path, "egg")["mesh"]
    scan = upload(client, auth, mesh, units="mm").json()
    ingest_job = scan["links"]["ingest_job"].removeprefix("/jobs/")
    assert _ended(client, ingest_job, curator)["status"] == "succeeded"
    assert client.get(f"/scans/{scan['id']}").json()["status"] == "ready"

    scan_id = scan["id"]
    jobs = {"ingest": ingest_job}
    jobs["analysis"] = client.post(f"/scans/{scan_id}/analyses", headers=curator).json()["id"]
    jobs["segmentation"] = client.post(
        f"/scans/{scan_id}/segmentations", headers=curator, json={}
    ).json()["id"]
    jobs["enhancement"] = client.post(
        f"/scans/{scan_id}/enhancements", headers=curator, json={"preset": "strong"}
    ).json()["id"]
    with open(mesh, "rb") as f:
        searched = client.post(
            "/search", headers=curator, files={"file": ("query.ply", f, "application/octet-stream")}
        )
    assert searched.status_code == 202, searched.text
    jobs["search"] = searched.json()["id"]
    segmentation = _ended(client, jobs["segmentation"], curator)
    assert segmentation["status"] == "succeeded", segmentation
    order = client.post(
        "/fabrication-jobs",
        headers=curator,
        json={"source": {"segmentation_id": jobs["segmentation"]}, "product": "motif"},
    )
    assert order.status_code == 202, order.text
    jobs["fabrication"] = order.json()["id"]

    ended = {kind: _ended(client, job_id, curator) for kind, job_id in jobs.items()}
    fired: dict[str, list[str]] = {kind: [] for kind in KINDS}
    for kind, point, _ in FIRED.findall(worker.log_path.read_text()):
        fired[kind].append(point)
    for kind, job in ended.items():
        assert job["status"] == "succeeded", (kind, job)
        assert fired[kind] == list(POINTS), (kind, fired[kind])  # killed once at each point
        # the last kill came after the outcome was committed: no attempt ran past it
        assert job["attempts"] == len(POINTS), (kind, job["attempts"])
        assert job["result"] and job["files"], (kind, job)
    assert_consistent(settings, collect=True)
