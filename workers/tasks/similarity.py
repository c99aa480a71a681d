"""Similarity work on the workers: fanned-out SIFT-flow alignments, and the analysis of a
search's query mesh (``POST /search``), which is analysed like an upload but not stored.

``siftflow_distances`` is not a job: it is a short, stateless piece of one query's
re-ranking that the API sends as part of a Celery group and waits for. Its answer comes back
through the result backend; a lost one costs the query a fallback, nothing more.
"""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.jobs.kinds import SEARCH, SIFTFLOW_DISTANCES_TASK, SIMILARITY_QUEUE
from service.jobs.models import Job
from workers.celery_app import app
from workers.geometry.analysis import analyse_mesh
from workers.geometry.mesh_io import MeshFormatError, load_mesh
from workers.geometry.pictures import read_grayscale
from workers.geometry.retrieval import siftflow_rerank
from workers.runtime import JobContext, JobOutcome, run_job, runtime


@app.task(name=SIFTFLOW_DISTANCES_TASK, queue=SIMILARITY_QUEUE, ignore_result=False)
def siftflow_distances(query_view_sha256: str, candidate_view_sha256s: list[str]) -> list[float]:
    """SIFT-flow distances from one best view to each of a few others (blob hashes)."""
    blobs = runtime().blobs
    query = read_grayscale(blobs.path(query_view_sha256))
    views = [read_grayscale(blobs.path(sha)) for sha in candidate_view_sha256s]
    return [float(d) for d in siftflow_rerank(query, views)]


def analyse_query(ctx: JobContext) -> JobOutcome:
    """Analyse the uploaded query mesh; the result holds its retrieval features."""
    name, fmt = str(ctx.params["query_file"]), str(ctx.params["format"])
    path = ctx.blobs.query_path(name)
    if not path.is_file():
        return JobOutcome.failed(
            "The query mesh is gone", "a search's mesh is kept only until it is analysed"
        )
    ctx.progress(0.02, f"reading {fmt.upper()}")
    try:
        mesh = load_mesh(path, fmt)
    except MeshFormatError as exc:
        ctx.blobs.drop_query(name)
        return JobOutcome.failed("The file is not a usable mesh", str(exc))
    if len(mesh.faces) == 0:
        ctx.blobs.drop_query(name)
        return JobOutcome.failed("Nothing to search with", "the mesh has no faces")
    settings = ctx.settings
    analysis = analyse_mesh(
        mesh.vertices,
        mesh.faces,
        target_faces=settings.analysis_target_faces,
        viewpoints=settings.analysis_viewpoints,
        view_size=settings.analysis_view_size,
        progress=ctx.progress,
    )
    ctx.progress(0.97, "storing the query's best view")
    hashes = {
        file_name: ctx.save_file(file_name, data, media_type)
        for file_name, (data, media_type) in analysis.files.items()
        if file_name in ("best-view.png", "saliency.png", "thumbnail.png")
    }
    descriptors = analysis.summary["descriptors"]
    # not stored unless asked: only the derived features stay, once they are committed (a
    # crash before that must leave the mesh for the retry)
    ctx.after_commit.append(lambda: ctx.blobs.drop_query(name))
    return JobOutcome.succeeded(
        {
            "filename": ctx.params.get("filename"),
            "vertex_count": len(mesh.vertices),
            "face_count": len(mesh.faces),
            "best_view": analysis.summary["best_view"],
            "features": {  # each descriptor under its registry key (QueryFeatures.of)
                **descriptors,
                "flat_boundary_fraction": analysis.summary["flat_boundary"]["fraction"],
                "best_view_sha256": hashes["best-view.png"],
            },
            "timings": analysis.summary["timings"],
        },
        message="query analysed; rank the collection with GET /searches/{id}",
    )


def _drop_query_file(session: Session, job: Job, detail: str) -> None:
    name = job.params.get("query_file")
    if name:
        runtime().blobs.drop_query(str(name))


@app.task(name=SEARCH.task, queue=SEARCH.queue)
def search(job_id: str) -> str | None:
    status = run_job(job_id, analyse_query, on_failure=_drop_query_file)
    return status.value if status else None
