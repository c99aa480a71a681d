from __future__ import annotations

from fastapi import APIRouter, Request, Response, status

from service.deps import AdminKey, AnyKey, KeysDep, SessionDep
from service.errors import Forbidden, Invalid, NotFound, Unauthorized, problem_responses
from service.keys.schemas import AuditEntryOut, AuditPage, IssuedKeyOut, KeyCreate, KeyOut
from service.paging import Limit, Offset, link_pages

router = APIRouter(
    prefix="/keys", tags=["keys"], responses=problem_responses(Unauthorized, Forbidden)
)


@router.post(
    "",
    status_code=status.HTTP_201_CREATED,
    response_model=IssuedKeyOut,
    responses=problem_responses(Invalid),
)
def create_key(body: KeyCreate, session: SessionDep, keys: KeysDep, _: AdminKey) -> IssuedKeyOut:
    issued = keys.issue(body.role, body.name, body.expires_at)
    session.commit()
    return IssuedKeyOut(**KeyOut.model_validate(issued.key).model_dump(), secret=issued.secret)


@router.get("/me", response_model=KeyOut)
def my_key(key: AnyKey) -> KeyOut:
    """The key this request is made with: its role, name, expiry and last use."""
    return KeyOut.model_validate(key)


@router.get("", response_model=list[KeyOut])
def list_keys(keys: KeysDep, _: AdminKey) -> list[KeyOut]:
    return [KeyOut.model_validate(k) for k in keys.list()]


@router.delete("/{key_id}", response_model=KeyOut, responses=problem_responses(NotFound))
def revoke_key(key_id: str, session: SessionDep, keys: KeysDep, _: AdminKey) -> KeyOut:
    key = keys.revoke(key_id)
    session.commit()
    return KeyOut.model_validate(key)


audit_router = APIRouter(
    prefix="/audit", tags=["keys"], responses=problem_responses(Unauthorized, Forbidden)
)


@audit_router.get("", response_model=AuditPage)
def audit_log(
    request: Request,
    response: Response,
    keys: KeysDep,
    _: AdminKey,
    key_id: str | None = None,
    limit: Limit = 50,
    offset: Offset = 0,
) -> AuditPage:
    """Every write to the API, newest first: who (key, role), what (method, path, status),
    when; ``key_id`` narrows it to one key."""
    rows, total = keys.audit_page(key_id=key_id, limit=limit, offset=offset)
    link_pages(request, response, limit=limit, offset=offset, total=total, returned=len(rows))
    return AuditPage(
        items=[AuditEntryOut.model_validate(r) for r in rows], total=total, limit=limit,
        offset=offset,
    )  # fmt: skip
