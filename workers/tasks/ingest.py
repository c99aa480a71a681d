"""Ingest: parse an uploaded scan and describe it, or reject it with the reason."""

from __future__ import annotations

from sqlalchemy.orm import Session

from service.db import utcnow
from service.graphs.kinds import SCAN
from service.graphs.repository import OutboxRepository
from service.jobs.kinds import ANALYSIS, INGEST
from service.jobs.models import Job
from service.scans.models import Scan, ScanStatus
from workers.celery_app import app
from workers.geometry.mesh_check import degenerate_surface
from workers.geometry.mesh_io import MeshFormatError, load_mesh
from workers.geometry.mesh_stats import describe_mesh
from workers.runtime import JobContext, JobOutcome, run_job


def ingest_scan(ctx: JobContext) -> JobOutcome:
    scan = ctx.session.get(Scan, ctx.scan_id) if ctx.scan_id else None
    if scan is None:
        return JobOutcome.failed("Scan not found", f"scan {ctx.scan_id} was deleted")
    ctx.progress(0.05, f"parsing {scan.format.upper()}")
    try:
        mesh = load_mesh(ctx.blobs.path(scan.sha256), scan.format)
    except MeshFormatError as exc:
        scan.status, scan.reason, scan.ingested_at = ScanStatus.rejected, str(exc), utcnow()
        return JobOutcome.failed("The file is not a usable mesh", str(exc))
    ctx.progress(0.6, f"describing {len(mesh.vertices):,} vertices")
    stats = describe_mesh(mesh.vertices, mesh.faces)
    flat = degenerate_surface(mesh.vertices, mesh.faces, stats.surface_area)
    if flat is not None:  # nothing any analysis, cut or print could work on
        scan.status, scan.reason, scan.ingested_at = ScanStatus.rejected, flat, utcnow()
        return JobOutcome.failed("The file is not a usable mesh", flat)

    scan.vertex_count, scan.face_count = stats.vertex_count, stats.face_count
    scan.bbox_min, scan.bbox_max = list(stats.bbox_min), list(stats.bbox_max)
    scan.surface_area = stats.surface_area
    scan.is_watertight = stats.is_watertight
    scan.component_count = stats.component_count
    scan.has_vertex_colors = mesh.vertex_colors is not None
    scan.units = scan.declared_units or mesh.units
    report = {
        **stats._asdict(),
        "notes": list(mesh.notes),
        "units": scan.units,
        "units_source": "declared at upload"
        if scan.declared_units
        else ("read from the file" if mesh.units else "unknown"),
    }
    scan.mesh_report = report
    scan.status, scan.reason, scan.ingested_at = ScanStatus.ready, None, utcnow()
    ctx.save_json("mesh-report.json", report)
    OutboxRepository(ctx.session).add(SCAN, scan.id)  # the report joins the scan's graph
    if ctx.settings.analysis_on_ingest or ctx.params.get("analyse"):
        ctx.enqueue(ANALYSIS.name, scan_id=scan.id)
    return JobOutcome.succeeded(
        {
            "scan_id": scan.id,
            "status": scan.status,
            "vertex_count": stats.vertex_count,
            "face_count": stats.face_count,
        },
        message=f"ready: {stats.vertex_count:,} vertices, {stats.face_count:,} faces",
    )


def mark_scan_failed(session: Session, job: Job, detail: str) -> None:
    scan = session.get(Scan, job.scan_id) if job.scan_id else None
    if scan is not None and scan.status == ScanStatus.pending:
        scan.status, scan.reason = ScanStatus.failed, f"ingest did not finish: {detail}"


@app.task(name=INGEST.task, queue=INGEST.queue)
def ingest(job_id: str) -> str | None:
    status = run_job(job_id, ingest_scan, on_failure=mark_scan_failed)
    return status.value if status else None
