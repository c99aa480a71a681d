from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Query, Request, Response, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse

from service.deps import BlobsDep, CuratorKey, ScansDep, SessionDep, SettingsDep
from service.errors import (
    Forbidden,
    Invalid,
    InvalidMesh,
    NotFound,
    PayloadTooLarge,
    Unauthorized,
    UnsupportedMediaType,
    problem_responses,
)
from service.jobs.schemas import JobOut
from service.linked_data import NEGOTIATED_RESPONSES, represent
from service.paging import Limit, Offset, link_pages
from service.scans.models import ScanStatus
from service.scans.schemas import ScanOut, ScanPage, ScanPatch
from service.scans.upload import ACCESS_FIELDS, UP_AXIS_FIELD, mesh_upload_body, receive_upload
from workers.geometry.mesh_io import SUPPORTED_FORMATS

router = APIRouter(prefix="/scans", tags=["scans"])
WRITE_ERRORS = (Unauthorized, Forbidden, NotFound)

MEDIA_TYPES = {
    "ply": "application/x-ply",
    "obj": "model/obj",
    "stl": "model/stl",
    "off": "application/x-off",
    "glb": "model/gltf-binary",
    "gltf": "model/gltf+json",
    "zip": "application/zip",
}


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=ScanOut,
    responses={
        200: {
            "description": "These exact bytes were uploaded before: the existing scan",
            "model": ScanOut,
        },
        **problem_responses(
            Unauthorized, Forbidden, Invalid, InvalidMesh, PayloadTooLarge, UnsupportedMediaType
        ),
    },
    openapi_extra=mesh_upload_body("The scan", up_axis=UP_AXIS_FIELD, **ACCESS_FIELDS),
)
async def upload_scan(
    request: Request,
    scans: ScansDep,
    blobs: BlobsDep,
    settings: SettingsDep,
    _: CuratorKey,
) -> JSONResponse:
    """Upload a scan. It is stored at once and ingested in the background; poll the scan
    (or its ingest job) until `status` is `ready` or `rejected`."""
    received = await receive_upload(request, blobs, settings.max_upload_bytes)
    registered = await run_in_threadpool(scans.register_upload, received)  # commits, pushes
    job_id = registered.ingest_job.id if registered.ingest_job else None
    body = ScanOut.of(registered.scan, ingest_job_id=job_id).model_dump(mode="json")
    return JSONResponse(
        body,
        status_code=201 if registered.created else 200,
        headers={"Location": f"/scans/{registered.scan.id}"},
    )


@router.get("", response_model=ScanPage)
def list_scans(
    request: Request,
    response: Response,
    scans: ScansDep,
    status: ScanStatus | None = None,
    format: Annotated[str | None, Query(pattern="^(" + "|".join(SUPPORTED_FORMATS) + ")$")] = None,
    limit: Limit = 50,
    offset: Offset = 0,
) -> ScanPage:
    rows, total = scans.page(status=status, fmt=format, limit=limit, offset=offset)
    link_pages(request, response, limit=limit, offset=offset, total=total, returned=len(rows))
    return ScanPage(items=[ScanOut.of(s) for s in rows], total=total, limit=limit, offset=offset)


@router.get(
    "/{scan_id}",
    response_model=ScanOut,
    responses={**NEGOTIATED_RESPONSES, **problem_responses(NotFound)},
)
def get_scan(
    scan_id: str,
    request: Request,
    session: SessionDep,
    scans: ScansDep,
    settings: SettingsDep,
) -> Response:
    """The scan as JSON, or as CRMdig linked data (a D9 Data Object and what was derived
    from it) in Turtle, JSON-LD, RDF/XML or N-Triples."""
    scan, job = scans.get_with_ingest_job(scan_id)
    return represent(
        request,
        lambda: ScanOut.of(scan, ingest_job_id=job.id if job else None).model_dump(mode="json"),
        lambda: scans.graph(scan_id),
        page=f"/view/scans/{scan.id}",
    )


@router.get(
    "/{scan_id}/file",
    response_class=FileResponse,
    responses={
        206: {"description": "Part of the file (Range request)"},
        **problem_responses(NotFound),
    },
)
def get_scan_file(
    scan_id: str,
    scans: ScansDep,
    blobs: BlobsDep,
) -> FileResponse:
    """The original bytes as uploaded, with the licence they come under in `Link` (its
    own, else its object's). Supports `Range` requests."""
    scan = scans.get(scan_id)
    path = blobs.path(scan.sha256)
    if not path.is_file():
        raise NotFound(f"the file of scan {scan_id} is missing from the blob store")
    return FileResponse(
        path,
        media_type=MEDIA_TYPES.get(scan.format, "application/octet-stream"),
        filename=scan.filename,
        headers={"ETag": f'"{scan.sha256}"', **scans.licence_headers(scan)},
    )


@router.patch(
    "/{scan_id}",
    response_model=ScanOut,
    responses=problem_responses(*WRITE_ERRORS, Invalid),
)
def patch_scan(
    scan_id: str,
    session: SessionDep,
    scans: ScansDep,
    _: CuratorKey,
    response: Response,
    patch: Annotated[ScanPatch, Body()],
) -> ScanOut:
    """Set what a curator knows about the file: its up axis (a change re-runs the analysis
    of an analysed scan; its job is linked as `analysis_job` and in `Location`), who may see
    it and under what licence."""
    job = scans.set_up_axis(scan_id, patch.up_axis) if patch.up_axis is not None else None
    ingest = scans.set_units(scan_id, patch.units) if patch.units is not None else None
    if patch.model_fields_set & {"visibility", "embargo_until", "rights"}:
        scans.set_access(scan_id, patch)
    session.commit()  # and the job published
    out = ScanOut.of(scans.get(scan_id))
    if job is not None:
        out.links["analysis_job"] = f"/jobs/{job.id}"
        response.headers["Location"] = f"/jobs/{job.id}"
    if ingest is not None:
        out.links["ingest_job"] = f"/jobs/{ingest.id}"
    return out


@router.post(
    "/{scan_id}/ingest",
    status_code=status.HTTP_202_ACCEPTED,
    response_model=JobOut,
    responses=problem_responses(*WRITE_ERRORS),
)
def reingest_scan(
    scan_id: str,
    session: SessionDep,
    scans: ScansDep,
    _: CuratorKey,
    response: Response,
) -> JobOut:
    """Run ingest again (e.g. after a `failed` ingest). Returns the job."""
    job = scans.reingest(scan_id)
    session.commit()  # and the job published
    response.headers["Location"] = f"/jobs/{job.id}"
    return JobOut.of(job)


@router.delete(
    "/{scan_id}", status_code=status.HTTP_204_NO_CONTENT, responses=problem_responses(*WRITE_ERRORS)
)
def delete_scan(
    scan_id: str,
    session: SessionDep,
    scans: ScansDep,
    _: CuratorKey,
) -> Response:
    """Delete the scan, its jobs and their files (not while an object's record lists it)."""
    scans.delete(scan_id)
    session.commit()  # and the graph's removal pushed, the orphaned blobs deleted
    return Response(status_code=status.HTTP_204_NO_CONTENT)
