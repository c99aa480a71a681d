"""Analysis: saliency, the best 2D view, pictures and baseline descriptors of a ready scan.

The job's files are the derived data (CRMdig D9 Data Objects derived from the scan, see
``service.graphs.build.derived_file_graph``); ``analysis.json`` holds the figures.
"""

from __future__ import annotations

from service.graphs.kinds import SCAN
from service.graphs.repository import OutboxRepository
from service.jobs.kinds import ANALYSIS
from service.scans.models import Scan, ScanStatus
from service.similarity.service import SimilarityService
from workers.celery_app import app
from workers.geometry.analysis import analyse_mesh
from workers.geometry.mesh_io import MeshFormatError, load_mesh
from workers.geometry.up_axis import declared_up_axis
from workers.runtime import JobContext, JobOutcome, run_job


def analyse_scan(ctx: JobContext) -> JobOutcome:
    scan = ctx.session.get(Scan, ctx.scan_id) if ctx.scan_id else None
    if scan is None:
        return JobOutcome.failed("Scan not found", f"scan {ctx.scan_id} was deleted")
    if scan.status != ScanStatus.ready:
        return JobOutcome.failed(
            "The scan is not ready",
            f"scan {scan.id} is {scan.status}; only ingested scans are analysed",
        )
    ctx.progress(0.02, f"reading {scan.format.upper()}")
    try:
        mesh = load_mesh(ctx.blobs.path(scan.sha256), scan.format)
    except MeshFormatError as exc:  # ingest accepted it; the blob must have changed
        return JobOutcome.failed("The file is not a usable mesh", str(exc))
    if len(mesh.faces) == 0:
        return JobOutcome.failed("Nothing to analyse", "the scan has no faces (a point cloud)")
    settings = ctx.settings
    analysis = analyse_mesh(
        mesh.vertices,
        mesh.faces,
        target_faces=int(ctx.params.get("target_faces", settings.analysis_target_faces)),
        viewpoints=int(ctx.params.get("viewpoints", settings.analysis_viewpoints)),
        view_size=int(ctx.params.get("view_size", settings.analysis_view_size)),
        up=declared_up_axis(scan.up_axis, scan.format),  # None: estimated in the analysis
        vertex_colors=mesh.vertex_colors,
        whole_mesh_faces=settings.analysis_whole_mesh_faces,
        units=scan.units,  # recorded in web.glb's extras
        progress=ctx.progress,
    )
    # the last progress report before this session writes: on SQLite a heartbeat's write
    # would wait for this session's lock
    ctx.progress(0.96, "storing the results and asking labelled neighbours for a pattern")
    hashes = {
        name: ctx.save_file(name, data, media_type)
        for name, (data, media_type) in analysis.files.items()
    }
    ctx.save_json("analysis.json", {"scan_id": scan.id, **analysis.summary})
    OutboxRepository(ctx.session).add(SCAN, scan.id)  # the derived files join the scan's graph

    similarity = SimilarityService(ctx.session, settings.base_iri)
    similarity.store_features(
        scan.id,
        ctx.job_id,
        descriptors=analysis.summary["descriptors"],
        flat_boundary_fraction=analysis.summary["flat_boundary"]["fraction"],
        best_view_sha256=hashes["best-view.png"],
    )
    suggested = similarity.enrich(
        scan.id, k=settings.enrichment_neighbours, threshold=settings.enrichment_threshold
    )
    best = analysis.summary["best_view"]
    return JobOutcome.succeeded(
        {
            "scan_id": scan.id,
            "best_view": best,
            "up_axis": analysis.summary["up_axis"],
            "simplified": analysis.summary["simplified"],
            "timings": analysis.summary["timings"],
            "suggestions": len(suggested),
        },
        message=f"analysed: best view {best['index']} of {best['viewpoints']}",
    )


@app.task(name=ANALYSIS.task, queue=ANALYSIS.queue)
def analyse(job_id: str) -> str | None:
    status = run_job(job_id, analyse_scan)
    return status.value if status else None
