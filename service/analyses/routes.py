"""The analysis of a scan: its figures, and the pictures a curator looks at to see why two
scans were matched (the best view, the saliency on it, a thumbnail, the coloured mesh, the
web copy for a browser 3D viewer)."""

from __future__ import annotations

import json
from typing import Annotated

from fastapi import APIRouter, Body, Response, status
from fastapi.responses import FileResponse

from service.analyses.schemas import AnalysisOut, AnalysisRequest
from service.deps import AnalysesDep, AnalystKey, BlobsDep, JobsDep, SessionDep
from service.errors import Conflict, Forbidden, NotFound, Unauthorized, problem_responses
from service.http_habits import cache_scope
from service.jobs.schemas import JobOut

router = APIRouter(prefix="/scans", tags=["analysis"])


@router.post(
    "/{scan_id}/analyses",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=JobOut,
    responses=problem_responses(Unauthorized, Forbidden, NotFound, Conflict),
)
def request_analysis(
    scan_id: str,
    session: SessionDep,
    analyses: AnalysesDep,
    _: AnalystKey,
    response: Response,
    options: Annotated[AnalysisRequest | None, Body()] = None,
) -> JobOut:
    """Queue an analysis of a ready scan: saliency, the best view over the viewpoints,
    pictures and descriptors. Every ingest queues one already (unless disabled)."""
    params = (options or AnalysisRequest()).params()
    job = analyses.request(scan_id, params)
    session.commit()
    response.headers["Location"] = f"/jobs/{job.id}"
    return JobOut.of(job)


@router.get(
    "/{scan_id}/analysis", response_model=AnalysisOut, responses=problem_responses(NotFound)
)
def get_analysis(scan_id: str, analyses: AnalysesDep, blobs: BlobsDep) -> AnalysisOut:
    """The latest finished analysis (figures, camera, descriptors) and links to its pictures."""
    done, pending = analyses.latest(scan_id)
    summary = None
    if done is not None:
        summary_file = next((f for f in done.files if f.name == "analysis.json"), None)
        if summary_file is not None and blobs.path(summary_file.sha256).is_file():
            summary = json.loads(blobs.path(summary_file.sha256).read_bytes())
    state = "ready" if done else ("none" if pending is None else str(pending.status))
    state = "pending" if state in ("queued", "running") else state
    links = {"self": f"/scans/{scan_id}/analysis", "scan": f"/scans/{scan_id}"}
    if done is not None:
        links |= {
            "best_view": f"/scans/{scan_id}/views/best.png",
            "saliency_picture": f"/scans/{scan_id}/saliency.png",
            "thumbnail": f"/scans/{scan_id}/thumbnail.png",
            "saliency_mesh": f"/scans/{scan_id}/saliency.ply",
            "web_copy": f"/scans/{scan_id}/web.glb",
            "job": f"/jobs/{done.id}",
        }
    return AnalysisOut(
        scan_id=scan_id,
        status=state,
        job=JobOut.of(done) if done else None,
        pending_job=JobOut.of(pending) if pending else None,
        summary=summary,
        links=links,
    )


def _picture_route(picture: str, media_type: str, doc: str) -> None:
    def get_picture(
        scan_id: str, analyses: AnalysesDep, jobs: JobsDep, blobs: BlobsDep
    ) -> FileResponse:
        job_file = analyses.file(scan_id, picture)
        path = blobs.path(job_file.sha256)
        if not path.is_file():
            raise NotFound(f"the blob of {job_file.name} is missing from the store")
        headers = {"ETag": f'"{job_file.sha256}"', **cache_scope(job_file, max_age=60)}
        return FileResponse(
            path, media_type=media_type, headers=headers | jobs.licence_headers(job_file)
        )

    get_picture.__doc__ = doc
    router.add_api_route(
        f"/{{scan_id}}/{picture}",
        get_picture,
        methods=["GET"],
        response_class=FileResponse,
        responses={200: {"content": {media_type: {}}}, **problem_responses(NotFound)},
        name=f"get_{picture.replace('/', '_').replace('.', '_')}",
    )


_picture_route(
    "views/best.png", "image/png", "The best 2D view (grayscale), the similarity descriptor."
)
_picture_route(
    "saliency.png",
    "image/png",
    "The best view coloured by saliency (warm = salient), with a colour bar.",
)
_picture_route("thumbnail.png", "image/png", "The best view in colour, at most 256 pixels a side.")
_picture_route(
    "preview.png",
    "image/png",
    "The best view in the scan's own colours (plaster grey without them), 512 pixels, upright.",
)
_picture_route(
    "saliency.ply", "application/x-ply", "The scan with per-vertex saliency colours (binary PLY)."
)
_picture_route(
    "web.glb",
    "model/gltf-binary",
    "The web copy for a browser 3D viewer: the analysis's simplification (about 100 k faces) "
    "as binary glTF 2.0, Y-up, centred, in the scan's units, its colours as COLOR_0 and the "
    "saliency in [0, 1] as the vertex attribute _SALIENCY.",
)
