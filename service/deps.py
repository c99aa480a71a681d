"""FastAPI dependencies as `Annotated` aliases: sessions, settings, the key, role guards."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Annotated, NamedTuple

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from service.access.gate import set_viewer
from service.access.levels import ANONYMOUS, Viewer
from service.analyses.service import AnalysisService
from service.assignments.service import AssignmentService
from service.audit import AUDIT_KEY
from service.blobs import BlobStore
from service.errors import Forbidden, Unauthorized
from service.fabrication.service import FabricationService
from service.graphs.repository import push_after_commit
from service.jobs.dispatch import JobDispatcher
from service.jobs.service import JobService
from service.keys.models import ApiKey
from service.keys.permissions import Permission, role_allows
from service.keys.service import KeyService
from service.objects.service import ObjectService
from service.restoration.service import RestorationService
from service.scans.service import ScanService
from service.settings import Settings
from service.similarity.service import SimilarityService
from service.web import session as web_session


# Cheap dependencies are async: a sync one costs a thread-pool hop per request.
async def _settings(request: Request) -> Settings:
    return request.app.state.settings


async def _blobs(request: Request) -> BlobStore:
    return request.app.state.blobs


async def _dispatcher(request: Request) -> JobDispatcher:
    return request.app.state.dispatcher


def _session(request: Request) -> Iterator[Session]:
    # Routes commit explicitly before they answer; anything left is rolled back here.
    session: Session = request.app.state.session_factory()
    push_after_commit(session, request.app.state.graph_sync)  # graphs reach the store at once
    try:
        # Every read through this session shows only what the caller may see
        # (service.access.gate), whether or not the route itself asks for a key.
        set_viewer(session, ANONYMOUS)
        key = authenticate(request, session)
        if key is not None:
            set_viewer(session, Viewer.of_role(key.role, key.id))
        request.state.api_key = key
        # what the pages show of the key, kept apart from the ORM row, which a closed
        # session expires (an error page renders after that)
        request.state.signed_in = SignedIn.of(key)
        yield session
    finally:
        session.rollback()
        session.close()


def authenticate(request: Request, session: Session) -> ApiKey | None:
    """The caller's key, ``None`` without one; 401 for a bad Authorization header. A key may
    also come from the pages' sign-in cookie (`service.web.session`): a stale one signs the
    caller out, and a write it authenticates must carry the CSRF token (else 403)."""
    header = request.headers.get("authorization")
    if header is None:
        return _cookie_key(request, session)
    scheme, _, secret = header.partition(" ")
    if scheme.lower() != "bearer" or not secret.strip():
        raise Unauthorized("send the API key as 'Authorization: Bearer <key>'")
    key = KeyService(session).authenticate(secret.strip())
    setattr(request.state, AUDIT_KEY, (key.id, key.role))  # who, for the audit log
    return key


def _cookie_key(request: Request, session: Session) -> ApiKey | None:
    secret = web_session.cookie_secret(request)
    if secret is None:
        return None
    try:
        key = KeyService(session).authenticate(secret)
    except Unauthorized:  # revoked or expired since: signed out
        return None
    if request.method not in web_session.SAFE_METHODS and not web_session.csrf_ok(
        secret, request.headers.get(web_session.CSRF_HEADER)
    ):
        raise Forbidden(
            "a write signed in by the pages' cookie must send its CSRF token "
            "(the X-CSRF-Token header); API clients send 'Authorization: Bearer <key>'"
        )
    setattr(request.state, AUDIT_KEY, (key.id, key.role))
    return key


class SignedIn(NamedTuple):
    id: str
    role: str
    name: str

    @classmethod
    def of(cls, key: ApiKey | None) -> SignedIn | None:
        return cls(key.id, key.role, key.name) if key is not None else None


SettingsDep = Annotated[Settings, Depends(_settings)]
BlobsDep = Annotated[BlobStore, Depends(_blobs)]
DispatcherDep = Annotated[JobDispatcher, Depends(_dispatcher)]
SessionDep = Annotated[Session, Depends(_session)]


def current_key(request: Request, session: SessionDep) -> ApiKey | None:
    """The caller's key (checked when the session was opened), ``None`` without one."""
    key: ApiKey | None = request.state.api_key
    return key


OptionalKey = Annotated[ApiKey | None, Depends(current_key)]


def require(*permissions: Permission) -> Callable[[ApiKey | None], ApiKey]:
    """A key whose role has any of ``permissions``."""
    wanted = " or ".join(p.value.replace("_", " ") for p in permissions)

    def guard(key: OptionalKey) -> ApiKey:
        if key is None:
            raise Unauthorized(f"this action needs an API key allowed to {wanted}")
        if not any(role_allows(key.role, p) for p in permissions):
            raise Forbidden(f"a {key.role} key may not {wanted}")
        return key

    return guard


CuratorKey = Annotated[ApiKey, Depends(require(Permission.write_collection))]
AnalystKey = Annotated[ApiKey, Depends(require(Permission.analyse))]
FabricatorKey = Annotated[ApiKey, Depends(require(Permission.fabricate))]
#: Restoration work on a scan (cut a motif, peel paint): researchers, curators, fabricators.
RestorerKey = Annotated[ApiKey, Depends(require(Permission.analyse, Permission.fabricate))]
#: Fabrication orders: fabricators and curators.
FabricationKey = Annotated[
    ApiKey, Depends(require(Permission.fabricate, Permission.write_collection))
]
AdminKey = Annotated[ApiKey, Depends(require(Permission.manage_keys))]
#: Any valid key, whatever its role (a key asking about itself).
AnyKey = Annotated[ApiKey, Depends(require(*Permission))]


# --- the domain services, built per request from the session and the app's parts --------
# (cheap constructors, so async: no thread-pool hop)


async def _analyses(
    session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> AnalysisService:
    return AnalysisService(session, settings, dispatcher)


async def _assignments(session: SessionDep, settings: SettingsDep) -> AssignmentService:
    return AssignmentService(session, settings.base_iri)


async def _fabrication(
    session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> FabricationService:
    return FabricationService(session, settings, dispatcher)


async def _jobs(
    session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> JobService:
    return JobService(session, dispatcher, settings)


async def _keys(session: SessionDep) -> KeyService:
    return KeyService(session)


async def _restoration(
    session: SessionDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> RestorationService:
    return RestorationService(session, settings, dispatcher)


async def _objects(session: SessionDep, settings: SettingsDep) -> ObjectService:
    return ObjectService(session, settings.base_iri)


async def _scans(
    session: SessionDep, blobs: BlobsDep, settings: SettingsDep, dispatcher: DispatcherDep
) -> ScanService:
    return ScanService(session, blobs, settings, dispatcher)


async def _similarity(session: SessionDep, settings: SettingsDep) -> SimilarityService:
    return SimilarityService(
        session, settings.base_iri, cache_entries=settings.similarity_cache_entries
    )


AnalysesDep = Annotated[AnalysisService, Depends(_analyses)]
AssignmentsDep = Annotated[AssignmentService, Depends(_assignments)]
FabricationDep = Annotated[FabricationService, Depends(_fabrication)]
JobsDep = Annotated[JobService, Depends(_jobs)]
KeysDep = Annotated[KeyService, Depends(_keys)]
RestorationDep = Annotated[RestorationService, Depends(_restoration)]
ObjectsDep = Annotated[ObjectService, Depends(_objects)]
ScansDep = Annotated[ScanService, Depends(_scans)]
SimilarityDep = Annotated[SimilarityService, Depends(_similarity)]
