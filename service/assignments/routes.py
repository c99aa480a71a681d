from __future__ import annotations

from fastapi import APIRouter, Request, Response, status
from fastapi.responses import JSONResponse
from sqlalchemy.orm import Session

from service.assignments.models import ReviewStatus
from service.assignments.schemas import AssignmentIn, AssignmentOut
from service.assignments.service import AssignmentService, Reviewed
from service.deps import AnalystKey, AssignmentsDep, CuratorKey, SessionDep, SettingsDep
from service.errors import Conflict, Forbidden, Invalid, NotFound, Unauthorized, problem_responses
from service.paging import Limit, Offset, link_pages

router = APIRouter(prefix="/assignments", tags=["assignments"])
WRITE_ERRORS = problem_responses(Unauthorized, Forbidden, Invalid, NotFound, Conflict)


def _answer(request: Request, reviewed: Reviewed, status_code: int) -> JSONResponse:
    base = request.app.state.settings.base_iri
    body = AssignmentOut.of(reviewed.assignment, base=base).model_dump(mode="json")
    return JSONResponse(
        body,
        status_code=status_code,
        headers={"Location": f"/assignments/{reviewed.assignment.id}"},
    )


@router.post(
    "", status_code=status.HTTP_201_CREATED, response_model=AssignmentOut, responses=WRITE_ERRORS
)
def record_assignment(
    guess: AssignmentIn,
    request: Request,
    session: SessionDep,
    assignments: AssignmentsDep,
    _: AnalystKey,
) -> JSONResponse:
    """Record a machine's guess (a pattern, motif or style) about an object or a scan, as an
    E13 Attribute Assignment with its confidence: never stated as a fact."""
    reviewed = assignments.record(guess)
    session.commit()
    return _answer(request, reviewed, 201)


@router.get("", response_model=list[AssignmentOut])
def list_assignments(
    request: Request,
    response: Response,
    assignments: AssignmentsDep,
    settings: SettingsDep,
    status: ReviewStatus | None = None,
    object_id: str | None = None,
    scan_id: str | None = None,
    limit: Limit = 50,
    offset: Offset = 0,
) -> list[AssignmentOut]:
    rows = assignments.page(
        status=status, object_id=object_id, scan_id=scan_id, limit=limit, offset=offset
    )
    link_pages(request, response, limit=limit, offset=offset, total=None, returned=len(rows))
    unseen = assignments.unseen_scans()
    return [AssignmentOut.of(a, base=settings.base_iri, unseen=unseen) for a in rows]


@router.post("/{assignment_id}/accept", response_model=AssignmentOut, responses=WRITE_ERRORS)
def accept_assignment(
    assignment_id: str,
    request: Request,
    session: SessionDep,
    assignments: AssignmentsDep,
    key: CuratorKey,
) -> JSONResponse:
    """Make the guess a curated statement: the term joins the object's record."""
    return review(request, session, assignments, assignment_id, accept=True, reviewer=key.id)


@router.post("/{assignment_id}/reject", response_model=AssignmentOut, responses=WRITE_ERRORS)
def reject_assignment(
    assignment_id: str,
    request: Request,
    session: SessionDep,
    assignments: AssignmentsDep,
    key: CuratorKey,
) -> JSONResponse:
    return review(request, session, assignments, assignment_id, accept=False, reviewer=key.id)


def review(
    request: Request, session: Session, assignments: AssignmentService, assignment_id: str,
    *, accept: bool, reviewer: str, object_id: str | None = None,
) -> JSONResponse:  # fmt: skip
    """The one accept/reject: by the guess's own URL or as an object's suggestion."""
    reviewed = assignments.review(
        assignment_id, accept=accept, reviewer=reviewer, object_id=object_id
    )
    session.commit()
    return _answer(request, reviewed, 200)
