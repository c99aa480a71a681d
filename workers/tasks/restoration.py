"""Restoration jobs on a scan: motif segmentation (seed 000 §4.1) and digital paint peeling
(§4.2). Thin layers: load the scan, call the pure functions, store the files."""

from __future__ import annotations

from typing import Any

import numpy as np

from service.graphs.kinds import SCAN
from service.graphs.repository import OutboxRepository
from service.jobs.kinds import ENHANCEMENT, SEGMENTATION
from workers.celery_app import app
from workers.geometry.enhancement import enhance, enhancement_previews
from workers.geometry.mesh_write import encode_ply, encode_stl
from workers.geometry.segmentation import SegmentationParams, motif_preview, segment_motif
from workers.job_inputs import load_scan, scan_units
from workers.runtime import JobContext, JobOutcome, run_job


def _stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary STL with a blank header: the scan's units are not always mm, which
    ``export.stl_bytes`` writes in its header. Normals are trimesh's, as before (on sliver
    faces ``encode_stl``'s own differ from them)."""
    import trimesh

    normals = trimesh.Trimesh(vertices, faces, process=False).face_normals
    return encode_stl(vertices, faces, header=bytes(80), normals=normals)


def _segmentation_params(options: dict[str, Any]) -> SegmentationParams:
    """The API's options (service.restoration.schemas.SegmentationParams) as the algorithm's."""
    names = {
        "simplify_faces": "analysis_faces",
        "candidate_fraction": "candidate_fraction",
        "ransac_iterations": "ransac_iterations",
        "cut_where_plain": "cut_where_plain",
    }
    given: dict[str, Any] = {names[k]: v for k, v in options.items() if k in names}
    if "edge_angle_degrees" in options:
        given["edge_angle"] = float(np.radians(options["edge_angle_degrees"]))
    return SegmentationParams(**given)


def _point(value: np.ndarray | None) -> list[float] | None:
    return None if value is None else [float(v) for v in value]


def segment_scan(ctx: JobContext) -> JobOutcome:
    loaded = load_scan(ctx)
    if isinstance(loaded, JobOutcome):
        return loaded
    scan, mesh = loaded
    mm, units_source = scan_units(scan)
    anchor = ctx.params.get("anchor")
    ctx.progress(0.1, "finding the anchor, its match and the cutting planes")
    try:
        result = segment_motif(
            mesh.vertices,
            mesh.faces,
            anchor=np.asarray(anchor, dtype=np.float64) if isinstance(anchor, list) else anchor,
            params=_segmentation_params(ctx.params.get("params", {})),
        )
    except ValueError as exc:  # e.g. a given anchor that cannot be used
        return JobOutcome.failed("The motif cannot be cut", str(exc))
    summary: dict[str, Any] = {
        "scan_id": scan.id,
        "found": result.found,
        "confidence": round(float(result.confidence), 4),
        "message": result.message,
        "units": units_source,
        "timings": result.timings,
    }
    if result.found:
        ctx.progress(0.9, "storing the motif")
        summary |= {
            "period_mm": float(result.period) * mm,
            # which candidate generator found it: the paper's stages or the axial-shift scan
            "path": result.path,
            "translation": [float(v) for v in result.translation],
            "axis": [float(v) for v in result.axis],
            "anchor": {"vertex": result.anchor_index, "point": _point(result.anchor_point)},
            "match": {"vertex": result.match_index, "point": _point(result.match_point)},
            "planes": [
                {"point": [float(v) for v in p], "normal": [float(v) for v in n]}
                for p, n in result.planes
            ],
            "repetitions": [float(r) for r in result.repetitions],
            "repetitions_mm": [float(r) * mm for r in result.repetitions],
            "motif": {
                "vertex_count": len(result.motif_vertices),
                "face_count": len(result.motif_faces),
            },
        }
        ply = encode_ply(result.motif_vertices, result.motif_faces, units=scan.units)
        ctx.save_file("motif.ply", ply, "application/x-ply")
        ctx.save_file("motif.stl", _stl(result.motif_vertices, result.motif_faces), "model/stl")
    ctx.save_file("preview.png", motif_preview(result, mesh.vertices, mesh.faces), "image/png")
    ctx.save_json("segmentation.json", summary)
    OutboxRepository(ctx.session).add(SCAN, scan.id)  # the motif joins the scan's graph
    message = (
        f"motif cut: period {summary['period_mm']:.1f} mm, confidence {result.confidence:.2f}"
        if result.found
        else f"no motif: {result.message}"
    )
    return JobOutcome.succeeded(summary, message=message)


def enhance_scan(ctx: JobContext) -> JobOutcome:
    loaded = load_scan(ctx)
    if isinstance(loaded, JobOutcome):
        return loaded
    scan, mesh = loaded
    ctx.progress(0.1, "building the multiscale representation")
    mm, units_source = scan_units(scan)
    peel_mm = ctx.params.get("peel_mm")
    try:
        result = enhance(
            mesh.vertices,
            mesh.faces,
            coefficients=ctx.params.get("coefficients"),
            preset=ctx.params.get("preset"),
            peel=None if peel_mm is None else float(peel_mm) / mm,
        )
    except ValueError as exc:  # e.g. the mesh stops before a level that has a coefficient
        return JobOutcome.failed("The enhancement cannot be made", str(exc))
    ctx.progress(0.85, "storing the enhanced mesh and the previews")
    before, after = enhancement_previews(mesh.vertices, result.vertices, mesh.faces)
    enhanced = encode_ply(result.vertices, mesh.faces, units=scan.units)
    ctx.save_file("enhanced.ply", enhanced, "application/x-ply")
    ctx.save_file("before.png", before, "image/png")
    ctx.save_file("after.png", after, "image/png")
    moved = np.linalg.norm(result.vertices - mesh.vertices, axis=1)
    summary = {
        "scan_id": scan.id,
        "preset": ctx.params.get("preset"),
        "coefficients": [float(c) for c in result.coefficients],
        "scales": len(result.coefficients),
        "peel_mm": float(result.peel) * mm,
        "levels_computed": result.multiscale.levels,
        "stopped_by": result.multiscale.stopped_by,
        "displacement_mm": {
            "mean": float(moved.mean()) * mm,
            "max": float(moved.max()) * mm,
        },
        "units": units_source,
        "seconds": [float(t) for t in result.multiscale.seconds],
    }
    ctx.save_json("enhancement.json", summary)
    OutboxRepository(ctx.session).add(SCAN, scan.id)
    return JobOutcome.succeeded(summary, message=f"enhanced over {summary['scales']} scales")


@app.task(name=SEGMENTATION.task, queue=SEGMENTATION.queue)
def segment(job_id: str) -> str | None:
    status = run_job(job_id, segment_scan)
    return status.value if status else None


@app.task(name=ENHANCEMENT.task, queue=ENHANCEMENT.queue)
def enhance_task(job_id: str) -> str | None:
    status = run_job(job_id, enhance_scan)
    return status.value if status else None
