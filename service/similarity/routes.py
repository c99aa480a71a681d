"""Shape retrieval ("find mouldings like this one") and the suggestions enrichment makes."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel

from service.assignments.routes import WRITE_ERRORS, review
from service.assignments.schemas import AssignmentOut
from service.blobs import BlobStore
from service.deps import (
    AnalystKey,
    AssignmentsDep,
    BlobsDep,
    CuratorKey,
    JobsDep,
    OptionalKey,
    ScansDep,
    SessionDep,
    SettingsDep,
    SimilarityDep,
)
from service.errors import (
    Conflict,
    Forbidden,
    Invalid,
    InvalidMesh,
    NotFound,
    PayloadTooLarge,
    TooManyRequests,
    Unauthorized,
    UnsupportedMediaType,
    problem_responses,
)
from service.jobs.kinds import SEARCH
from service.jobs.models import Job, JobStatus
from service.keys.models import ApiKey
from service.keys.permissions import Permission, role_allows
from service.scans.upload import mesh_upload_body, receive_upload
from service.settings import Settings
from service.similarity.admission import COSTLY_QUERIES
from service.similarity.rerank import CeleryReranker, LocalReranker, Reranker
from service.similarity.service import MAX_K, Admission, Match, QueryFeatures, Ranking
from workers.geometry.retrieval_methods import DEFAULT_METHOD, METHODS

router = APIRouter(tags=["similarity"])


def _method_query() -> Any:
    """The ``method`` parameter, checked against the ranking-method registry when the
    request comes (so a method registered later is accepted); the schema lists the methods
    registered when the app was built."""
    described = "; ".join(f"`{name}`: {m.summary}" for name, m in METHODS.items())
    return Query(
        description=f"How to rank: {described}",
        json_schema_extra={"enum": list(METHODS)},
    )


def _checked(method: str) -> str:
    if method not in METHODS:
        raise Invalid(f"unknown method {method!r}; one of {', '.join(METHODS)}")
    return method


class SimilarScan(BaseModel):
    rank: int
    scan_id: str
    distance: float
    object_ids: list[str]
    links: dict[str, str]


class RerankInfo(BaseModel):
    candidates: int  # how many the best-view prefilter kept
    where: str  # "api" or "workers"
    tasks: int  # Celery tasks the alignments were fanned out to
    seconds: float


class SimilarPage(BaseModel):
    scan_id: str | None = None
    search_id: str | None = None
    method: str
    items: list[SimilarScan]
    rerank: RerankInfo | None = None
    cached: bool = False  # the ranking was computed for an earlier request
    links: dict[str, str] = {}


def _items(matches: list[Match]) -> list[SimilarScan]:
    return [
        SimilarScan(
            rank=rank,
            scan_id=m.scan_id,
            distance=m.distance,
            object_ids=m.object_ids,
            links={
                "scan": f"/scans/{m.scan_id}",
                "best_view": f"/scans/{m.scan_id}/views/best.png",
                **({"object": f"/objects/{m.object_ids[0]}"} if m.object_ids else {}),
            },
        )
        for rank, m in enumerate(matches, start=1)
    ]


def _rerank_info(ranking: Ranking) -> RerankInfo | None:
    r = ranking.reranked
    if r is None:
        return None
    return RerankInfo(
        candidates=len(r.distances), where=r.where, tasks=r.tasks, seconds=round(r.seconds, 3)
    )


def _ranking_options(
    request: Request, settings: Settings, blobs: BlobStore, key: ApiKey | None, method: str
) -> dict[str, Any]:
    return {
        "reranker": _reranker(request, settings, blobs),
        "prefilter": settings.similarity_prefilter,
        "admit": _admission(request, settings, key, method),
    }


def _admission(request: Request, settings: Settings, key: ApiKey | None, method: str) -> Admission:
    """Who may start the re-ranking (only asked when the answer is not cached)."""

    def admit() -> Any:
        if key is None and not settings.costly_similarity_anonymous:
            free = ", ".join(name for name, m in METHODS.items() if not m.reranks)
            raise Unauthorized(
                f"method={method} aligns up to {settings.similarity_prefilter} best views "
                "with SIFT flow for this query (seconds of CPU), so it needs an API key of any "
                f"role; rankings already computed are served to anyone, and {free} need no key"
            )
        client = f"key:{key.id}" if key is not None else f"address:{_address(request)}"
        return COSTLY_QUERIES.admit(client, settings.costly_similarity_per_key)

    return admit


def _address(request: Request) -> str:
    return request.client.host if request.client is not None else "unknown"


def _page(ranking: Ranking, method: str, **ids: Any) -> SimilarPage:
    return SimilarPage(
        method=method,
        items=_items(ranking.matches),
        rerank=_rerank_info(ranking),
        cached=ranking.cached,
        **ids,
    )


def _reranker(request: Request, settings: Settings, blobs: BlobStore) -> Reranker:
    if settings.siftflow_fanout:
        return CeleryReranker(
            request.app.state.celery,
            blobs,
            chunk=settings.siftflow_fanout_chunk,
            timeout=settings.siftflow_fanout_timeout_seconds,
        )
    return LocalReranker(blobs)


@router.get(
    "/scans/{scan_id}/similar",
    response_model=SimilarPage,
    responses=problem_responses(NotFound, Conflict, Unauthorized, TooManyRequests),
)
def similar_scans(
    scan_id: str,
    request: Request,
    similarity: SimilarityDep,
    settings: SettingsDep,
    blobs: BlobsDep,
    key: OptionalKey,
    k: Annotated[int, Query(ge=1, le=MAX_K)] = 10,
    method: Annotated[str, _method_query()] = DEFAULT_METHOD,
) -> SimilarPage:
    """The k analysed scans most like this one, nearest first, with their best views, by
    one of the registered ranking methods (the `method` parameter). Rankings are cached until
    the collection changes (`cached` says so). A re-ranking method (`siftflow`) needs an API
    key unless its ranking is cached, and one key runs a bounded number at once (429)."""
    _checked(method)
    ranking = similarity.similar(
        scan_id, k=k, method=method, **_ranking_options(request, settings, blobs, key, method)
    )
    return _page(ranking, method, scan_id=scan_id)


_SEARCH_BODY = mesh_upload_body(
    "The query mesh",
    store={
        "type": "boolean",
        "default": False,
        "description": "Keep the mesh as a scan of the collection (curator key); it is "
        "ingested and analysed like any upload",
    },
)


def _flag(raw: str | None, name: str) -> bool:
    if raw is None or raw.strip().lower() in ("", "false", "0", "no"):
        return False
    if raw.strip().lower() in ("true", "1", "yes"):
        return True
    raise Invalid(f"{name} must be true or false, not {raw!r}")


@router.post(
    "/search",
    status_code=status.HTTP_202_ACCEPTED,
    responses=problem_responses(
        Unauthorized, Forbidden, Invalid, InvalidMesh, PayloadTooLarge, UnsupportedMediaType
    ),
    openapi_extra=_SEARCH_BODY,
)
async def search_by_mesh(
    request: Request,
    session: SessionDep,
    jobs: JobsDep,
    scans: ScansDep,
    blobs: BlobsDep,
    settings: SettingsDep,
    key: AnalystKey,
) -> JSONResponse:
    """Find scans like a mesh that is not in the collection. The mesh is analysed in the
    background like an upload (saliency, best view, descriptors) and then deleted; poll
    `GET /searches/{id}` for the ranking. With `store=true` it becomes a scan instead, and
    the answer points at `GET /scans/{id}/similar`."""
    received = await receive_upload(request, blobs, settings.max_upload_bytes)
    try:
        store = _flag(received.fields.pop("store", None), "store")  # the search's own field
    except Invalid:
        received.staged.discard()
        raise
    if store:
        if not role_allows(key.role, Permission.write_collection):
            received.staged.discard()
            raise Forbidden("store=true adds a scan to the collection: a curator key is needed")
        registered = await run_in_threadpool(scans.register_upload, received, analyse=True)
        scan_id = registered.scan.id
        return JSONResponse(
            {
                "scan_id": scan_id,
                "stored": True,
                "links": {"scan": f"/scans/{scan_id}", "results": f"/scans/{scan_id}/similar"},
            },
            status_code=202,
            headers={"Location": f"/scans/{scan_id}/similar"},
        )
    fmt = (await run_in_threadpool(scans.check_upload, received)).format
    query_file = blobs.keep_query(received.staged, fmt)
    try:
        job = jobs.create(
            SEARCH.name,
            params={"query_file": query_file, "format": fmt, "filename": received.filename},
        )
        session.commit()
    except BaseException:
        session.rollback()
        blobs.drop_query(query_file)
        raise
    return JSONResponse(
        {
            "id": job.id,
            "status": job.status,
            "stored": False,
            "links": {"self": f"/searches/{job.id}", "job": f"/jobs/{job.id}"},
        },
        status_code=202,
        headers={"Location": f"/searches/{job.id}"},
    )


@router.get(
    "/searches/{search_id}",
    response_model=SimilarPage,
    responses={
        202: {"description": "The query mesh is still being analysed; poll again"},
        **problem_responses(NotFound, InvalidMesh, Unauthorized, TooManyRequests),
    },
)
def search_results(
    search_id: str,
    request: Request,
    session: SessionDep,
    similarity: SimilarityDep,
    settings: SettingsDep,
    blobs: BlobsDep,
    key: OptionalKey,
    k: Annotated[int, Query(ge=1, le=MAX_K)] = 10,
    method: Annotated[str, _method_query()] = DEFAULT_METHOD,
) -> SimilarPage | JSONResponse:
    """The k analysed scans most like a search's query mesh, once it is analysed (202
    with the job's progress until then; a mesh that could not be analysed is a 422).
    Cached and admitted as `GET /scans/{id}/similar`."""
    _checked(method)
    job = session.get(Job, search_id)
    if job is None or job.kind != SEARCH.name:
        raise NotFound(f"no search {search_id}")
    if job.status in (JobStatus.queued, JobStatus.running):
        return JSONResponse(
            {
                "id": job.id,
                "status": job.status,
                "progress": job.progress,
                "message": job.message,
                "links": {"self": f"/searches/{job.id}", "job": f"/jobs/{job.id}"},
            },
            status_code=202,
            headers={"Retry-After": "1"},
        )
    if job.status != JobStatus.succeeded or not job.result:
        error = job.error or {}
        raise InvalidMesh(
            f"{error.get('title', 'the query could not be analysed')}: "
            f"{error.get('detail', job.status)}"
        )
    query = QueryFeatures.of(job.result["features"])
    ranking = similarity.rank(
        query, k=k, method=method, query_id=f"search:{job.id}",
        **_ranking_options(request, settings, blobs, key, method),
    )  # fmt: skip
    links = {"query_best_view": f"/jobs/{job.id}/files/best-view.png", "job": f"/jobs/{job.id}"}
    return _page(ranking, method, search_id=job.id, links=links)


@router.get(
    "/objects/{object_id}/suggestions",
    response_model=list[AssignmentOut],
    responses=problem_responses(NotFound),
)
def list_suggestions(
    object_id: str, similarity: SimilarityDep, settings: SettingsDep
) -> list[AssignmentOut]:
    """Pending machine guesses (E13 Attribute Assignments) about the object or its scans:
    pattern, motifs and style voted by labelled neighbours, and mould or moulding."""
    rows = similarity.suggestions(object_id)
    unseen = similarity.unseen_scans()
    return [AssignmentOut.of(a, base=settings.base_iri, unseen=unseen) for a in rows]


@router.post(
    "/objects/{object_id}/suggestions",
    response_model=list[AssignmentOut],
    responses=problem_responses(NotFound, Conflict),
)
def refresh_suggestions(
    object_id: str,
    session: SessionDep,
    similarity: SimilarityDep,
    settings: SettingsDep,
    _: AnalystKey,
) -> list[AssignmentOut]:
    """Ask the neighbours again now (e.g. after more of the collection was labelled); returns
    every pending suggestion."""
    similarity.refresh(
        object_id, k=settings.enrichment_neighbours, threshold=settings.enrichment_threshold
    )
    session.commit()  # and the new guesses' graphs pushed
    unseen = similarity.unseen_scans()
    return [
        AssignmentOut.of(a, base=settings.base_iri, unseen=unseen)
        for a in similarity.suggestions(object_id)
    ]


@router.post(
    "/objects/{object_id}/suggestions/{assignment_id}/accept",
    response_model=AssignmentOut,
    responses=WRITE_ERRORS,
)
def accept_suggestion(
    object_id: str, assignment_id: str, request: Request, session: SessionDep,
    assignments: AssignmentsDep, key: CuratorKey,
) -> JSONResponse:  # fmt: skip
    """The guess becomes a curated statement of the record."""
    return review(
        request, session, assignments, assignment_id, accept=True, reviewer=key.id,
        object_id=object_id,
    )  # fmt: skip


@router.post(
    "/objects/{object_id}/suggestions/{assignment_id}/reject",
    response_model=AssignmentOut,
    responses=WRITE_ERRORS,
)
def reject_suggestion(
    object_id: str, assignment_id: str, request: Request, session: SessionDep,
    assignments: AssignmentsDep, key: CuratorKey,
) -> JSONResponse:  # fmt: skip
    """The guess is kept as rejected and not suggested again."""
    return review(
        request, session, assignments, assignment_id, accept=False, reviewer=key.id,
        object_id=object_id,
    )  # fmt: skip
