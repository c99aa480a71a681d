"""The pages where people work on the collection: uploading scans (curators), reviewing the
guessed patterns and styles (curators), and ordering printable replicas (fabricators)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import HTMLResponse

from ontology.vocabulary import label_of, matches_of
from service.assignments.schemas import AssignmentOut
from service.deps import (
    AnalysesDep,
    AssignmentsDep,
    CuratorKey,
    FabricationKey,
    JobsDep,
    ObjectsDep,
    ScansDep,
    SettingsDep,
)
from service.errors import Conflict
from service.fabrication.schemas import FabricationParameters
from service.jobs.kinds import SEGMENTATION
from service.jobs.models import JobStatus
from service.web.pages import mark_page
from service.web.render import page
from workers.geometry.fabrication.products import PRODUCTS
from workers.geometry.mesh_io import SUPPORTED_FORMATS
from workers.geometry.units import DECLARABLE_UNITS
from workers.geometry.up_axis import UP_AXIS_CHOICES

router = APIRouter(include_in_schema=False, dependencies=[Depends(mark_page)])

REVIEW_PAGE = 50


@router.get("/upload", response_class=HTMLResponse)
def upload_page(
    request: Request,
    settings: SettingsDep,
    objects: ObjectsDep,
    _: CuratorKey,
    object: Annotated[str | None, Query(max_length=64)] = None,  # noqa: A002
) -> HTMLResponse:
    """Drag scans in; each is uploaded, ingested and analysed with its progress shown."""
    target = objects.get(object) if object else None
    return page(
        request,
        "upload.html",
        formats=SUPPORTED_FORMATS,
        units=DECLARABLE_UNITS,
        up_axes=UP_AXIS_CHOICES,
        max_bytes=settings.max_upload_bytes,
        target=target,
    )


@router.get("/suggestions", response_class=HTMLResponse)
def suggestions_page(
    request: Request,
    assignments: AssignmentsDep,
    objects: ObjectsDep,
    analyses: AnalysesDep,
    settings: SettingsDep,
    _: CuratorKey,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> HTMLResponse:
    """The guesses waiting for a curator, with the neighbours that voted for them."""
    rows = assignments.page(
        status="pending", object_id=None, scan_id=None, limit=REVIEW_PAGE, offset=offset
    )
    unseen = assignments.unseen_scans()
    items = [AssignmentOut.of(a, base=settings.base_iri, unseen=unseen) for a in rows]
    terms = {i.term: {"label": label_of(i.term), "matches": matches_of(i.term)} for i in items}
    for item in items:
        for vote in item.evidence.votes:
            terms.setdefault(vote.term, {"label": label_of(vote.term), "matches": ()})
    return page(
        request,
        "suggestions.html",
        items=items,
        subjects=_subjects(objects, analyses, items),
        terms=terms,
        offset=offset,
        more=len(items) == REVIEW_PAGE,
    )


def _subjects(
    objects: ObjectsDep, analyses: AnalysesDep, items: list[AssignmentOut]
) -> dict[str, dict[str, str | None]]:
    """What each guess is about, for its card: the object's title and a scan to picture
    (the guess's own scan, else the object's first analysed one)."""
    subjects: dict[str, dict[str, str | None]] = {}
    for item in items:
        obj = objects.objects.get(item.object_id) if item.object_id else None
        scans = [item.scan_id] if item.scan_id else []
        if obj is not None:
            scans += objects.objects.objects_scans(obj.id)
        pictured = analyses.analysed(scans)
        subjects[item.id] = {
            "title": obj.title if obj is not None else None,
            "scan": next((s for s in scans if s in pictured), None),
        }
    return subjects


@router.get("/view/scans/{scan_id}/fabricate", response_class=HTMLResponse)
def fabrication_page(
    scan_id: str,
    request: Request,
    scans: ScansDep,
    analyses: AnalysesDep,
    jobs: JobsDep,
    _: FabricationKey,
) -> HTMLResponse:
    """Choose what to make from the scan or one of its motifs, see the estimate, download."""
    scan = scans.get(scan_id)
    done, _pending = analyses.latest(scan_id)
    if done is None:
        raise Conflict(f"scan {scan_id} has not been analysed yet: nothing to fabricate from")
    motifs, _total = jobs.page(
        scan_id=scan_id, status=JobStatus.succeeded, kind=SEGMENTATION.name, limit=20, offset=0
    )
    defaults = FabricationParameters()
    return page(
        request,
        "fabricate.html",
        scan=scan,
        motifs=[m for m in motifs if (m.result or {}).get("found", True)],
        products=[(name, p.summary, p.needs_period) for name, p in PRODUCTS.items()],
        defaults=defaults,
        units=DECLARABLE_UNITS,
    )
