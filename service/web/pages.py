"""The collection's pages: search with facets, an object's record, a scan in 3D.

Routes are thin: they read through the same services as the API (so the gate shows each
visitor only what they may see) and hand the template plain values. What changes while a
page is open (jobs, similar scans) the page's script reads from the API itself.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from ontology.records import ObjectRecord
from ontology.vocabulary import label_of, matches_of
from service.deps import AnalysesDep, ObjectsDep, ScansDep, SessionDep, SettingsDep
from service.errors import Invalid
from service.linked_data import JSON, JSON_LD, rdf_response
from service.objects.facet_index import Search
from service.objects.facets import BY_NAME, FACETS, STATUS
from service.objects.models import HeritageObject
from service.objects.repository import ObjectRepository
from service.objects.schemas import ObjectOut
from service.objects.search import FacetSearch
from service.scans.schemas import ScanOut
from service.web.render import page


async def mark_page(request: Request) -> None:
    """Errors on these routes are pages too (service.errors)."""
    request.state.page = True


router = APIRouter(include_in_schema=False, dependencies=[Depends(mark_page)])

PAGE_SIZE = 24
MAX_CHOSEN = 50  # values chosen in one facet
MIN_YEAR, MAX_YEAR = -5000, 3000
#: The record downloads an object page offers: extension -> media type.
DOWNLOADS = {"json": JSON, "ttl": "text/turtle", "jsonld": JSON_LD}


def _chosen(request: Request) -> dict[str, frozenset[str]]:
    chosen = {}
    for name in (*BY_NAME, STATUS):
        values = frozenset(v for v in request.query_params.getlist(name) if v.strip())
        if len(values) > MAX_CHOSEN or any(len(v) > 200 for v in values):
            raise Invalid(f"choose at most {MAX_CHOSEN} values of {name}, each 200 characters")
        if values:
            chosen[name] = values
    return chosen


def _year(raw: str | None, name: str) -> int | None:
    """A year field of the search form: empty is no bound (the form sends its empty inputs)."""
    if raw is None or not raw.strip():
        return None
    try:
        year = int(raw)
    except ValueError:
        raise Invalid(f"{name} must be a year, such as 1820, not {raw!r}") from None
    if not MIN_YEAR <= year <= MAX_YEAR:
        raise Invalid(f"{name} must be a year between {MIN_YEAR} and {MAX_YEAR}")
    return year


def _term(value: str, vocabulary: bool = True) -> dict[str, Any]:
    """A value as a page shows it: a vocabulary slug by its label and AAT/FISH links."""
    return {
        "value": value,
        "label": label_of(value) if vocabulary else value,
        "matches": matches_of(value) if vocabulary else (),
    }


#: The facets the page shows, in order: (name, label, whether its values are vocabulary slugs)
SHOWN_FACETS = (
    *((f.name, f.label, f.vocabulary is not None) for f in FACETS),
    (STATUS, "Scan status", False),
)


@router.get("/", response_class=HTMLResponse)
def collection(
    request: Request,
    session: SessionDep,
    analyses: AnalysesDep,
    q: Annotated[str | None, Query(max_length=200)] = None,
    year_from: Annotated[str | None, Query(alias="from", max_length=8)] = None,
    year_to: Annotated[str | None, Query(alias="to", max_length=8)] = None,
    offset: Annotated[int, Query(ge=0, le=1_000_000)] = 0,
) -> HTMLResponse:
    years = _year(year_from, "from"), _year(year_to, "to")
    query = Search(_chosen(request), *years, q, limit=PAGE_SIZE, offset=offset)
    found = FacetSearch(session).page(query)
    scans = ObjectRepository(session).first_ready_scans([obj.id for obj in found.objects])
    pictured = analyses.analysed(scans.values())
    facets = [
        {
            "name": name,
            "label": label,
            "values": [
                {**_term(value, vocabulary), "count": count,
                 "chosen": value in query.chosen.get(name, ())}
                for value, count in found.counts[name]
            ],
        }
        for name, label, vocabulary in SHOWN_FACETS
    ]  # fmt: skip
    results = [
        {
            "id": obj.id,
            "title": obj.title,
            "accession": obj.accession_id,
            "kind": label_of(obj.kind),
            "style": label_of(obj.record["style"]) if obj.record.get("style") else None,
            "thumbnail": scans.get(obj.id) if scans.get(obj.id) in pictured else None,
        }
        for obj in found.objects
    ]
    return page(
        request,
        "collection.html",
        facets=facets,
        results=results,
        total=found.total,
        query=query,
        pages=_pages(request, found.total, offset),
    )


def _pages(request: Request, total: int, offset: int) -> dict[str, str | int | None]:
    def at(where: int) -> str:
        url = request.url.include_query_params(offset=where)
        return f"{url.path}?{url.query}"

    return {
        "first": offset + 1 if total else 0,
        "last": min(total, offset + PAGE_SIZE),
        "previous": at(max(0, offset - PAGE_SIZE)) if offset > 0 else None,
        "next": at(offset + PAGE_SIZE) if offset + PAGE_SIZE < total else None,
    }


@router.get("/view/objects/{object_id}", response_class=HTMLResponse)
def object_page(
    object_id: str,
    request: Request,
    objects: ObjectsDep,
    analyses: AnalysesDep,
    settings: SettingsDep,
) -> HTMLResponse:
    obj = objects.get(object_id)
    record = objects.shown(obj)
    source = _summary(objects.objects.get(record.made_from)) if record.made_from else None
    made = [objects.objects.get(i) for i in objects.objects.made_from_this(obj.id)]
    scan_ids = [link.scan for link in record.scans]
    return page(
        request,
        "object.html",
        obj=obj,
        record=record,
        iri=ObjectOut.of(obj, record, base=settings.base_iri).iri,
        terms=_record_terms(record),
        source=source,
        made=[_summary(o) for o in made if o is not None],
        scans=record.scans,
        pictured=analyses.analysed(scan_ids),
    )


def _summary(obj: HeritageObject | None) -> dict[str, str] | None:
    if obj is None:
        return None
    return {"id": obj.id, "title": obj.title, "kind": label_of(obj.kind)}


def _record_terms(record: ObjectRecord) -> list[tuple[str, list[dict[str, Any]]]]:
    """The record's vocabulary terms by facet, each with its label and AAT/FISH links."""
    rows = [
        ("Kind", [record.kind]),
        ("Style", [record.style] if record.style else []),
        ("Patterns", record.patterns),
        ("Motifs", record.motifs),
        ("Materials", record.materials),
        ("Techniques", record.techniques),
    ]
    return [(label, [_term(v) for v in values]) for label, values in rows if values]


@router.get("/view/objects/{object_id}/record.{extension}")
def download_record(
    object_id: str, extension: str, request: Request, objects: ObjectsDep, settings: SettingsDep
) -> Response:
    """The record as a file: its JSON, or its CIDOC-CRM graph as Turtle or JSON-LD."""
    media_type = DOWNLOADS.get(extension)
    if media_type is None:
        raise Invalid(f"the record downloads as {', '.join(DOWNLOADS)}, not {extension!r}")
    obj = objects.get(object_id)
    disposition = {"Content-Disposition": f'attachment; filename="{obj.accession_id}.{extension}"'}
    if media_type == JSON:
        body = ObjectOut.of(obj, objects.shown(obj), base=settings.base_iri).as_json()
        return JSONResponse(body, headers=disposition)  # the API's JSON, as a file
    response = rdf_response(objects.graph(obj), media_type, request=request)
    response.headers.update(disposition)
    return response


@router.get("/view/scans/{scan_id}", response_class=HTMLResponse)
def scan_page(
    scan_id: str, request: Request, scans: ScansDep, analyses: AnalysesDep, objects: ObjectsDep
) -> HTMLResponse:
    scan = scans.get(scan_id)
    done, pending = analyses.latest(scan_id)
    owners = [objects.objects.get(i) for i in objects.objects.objects_of_scan(scan_id)]
    return page(
        request,
        "scan.html",
        scan=ScanOut.of(scan),
        objects=[_summary(o) for o in owners if o is not None],
        analysed=done is not None,
        web_copy=done is not None and any(f.name == "web.glb" for f in done.files),
        pending=pending,
    )
