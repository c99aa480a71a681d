"""Derive every gated row's access from what it belongs to, so the filter in
`service.access.gate` compares two columns and never walks a chain at read time.

- an object: its record's ``visibility`` and ``embargo_until``;
- a scan: its own setting, else the most restrictive of its objects (public without any);
- a job: private to the key that asked for it (a kind that is the requester's); else
  (the service's own work, an ingest or analysis) its scan's;
- a job's file: the most restrictive of its job and its own setting;
- a machine guess: the object or scan it is about.

Row-local parts run before every flush; a change that reaches other rows (an object's
visibility or its scans) calls `refresh_scans` / `refresh_about_object`.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from ontology.records import ObjectRecord
from service.access.levels import OPEN, PRIVATE, Access, most_restrictive, own_access
from service.assignments.models import AttributeAssignment
from service.db import utcnow
from service.graphs.kinds import OBJECT, SCAN
from service.jobs.kinds import JOB_KINDS
from service.jobs.models import Job, JobFile
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan

# Core tables: reads below must see every row, whoever the session's viewer is.
_objects, _scans = HeritageObject.__table__, Scan.__table__
_jobs, _files = Job.__table__, JobFile.__table__
_links, _guesses = ObjectScan.__table__, AttributeAssignment.__table__


def _put(row: Any, access: Access) -> None:
    if row.access_level != access.level or row.public_from != access.public_from:
        row.access_level, row.public_from = access.level, access.public_from


def object_access(record: dict[str, Any]) -> Access:
    """An object's access from its record's JSON (as stored)."""
    return own_access(record.get("visibility", "public"), record.get("embargo_until")) or OPEN


def record_access(record: ObjectRecord) -> Access:
    """The same from a validated record."""
    return own_access(record.visibility, record.embargo_until) or OPEN


def _held(session: Session, model: type[Any], row_id: str | None) -> Any | None:
    """The session's own instance of a row, new in this flush or loaded: its derived access
    is current (parents are derived before what inherits from them: `_ORDER`)."""
    if row_id is None:
        return None
    return next(
        (r for r in (*session.new, *session.identity_map.values())
         if isinstance(r, model) and getattr(r, "id", None) == row_id),
        None,
    )  # fmt: skip


def _access_of(session: Session, model: type[Any], row_id: str | None) -> Access:
    """A row's derived access: from the session when it holds the row, else as stored."""
    if row_id is None:
        return OPEN
    held = _held(session, model, row_id)
    if held is not None:
        return Access(held.access_level or 0, held.public_from)
    table = model.__table__
    query = select(table.c.access_level, table.c.public_from).where(table.c.id == row_id)
    row = session.execute(query).first()
    return OPEN if row is None else Access(row[0] or 0, row[1])


def scan_access(session: Session, scan_id: str, visibility: str | None, embargo: Any) -> Access:
    own = own_access(visibility, embargo)
    if own is not None:
        return own
    parents = session.execute(
        select(_objects.c.access_level, _objects.c.public_from)
        .join(_links, _links.c.object_id == _objects.c.id)
        .where(_links.c.scan_id == scan_id)
    )
    return most_restrictive(*(Access(level or 0, end) for level, end in parents))


def _derive(session: Session, row: Any) -> None:
    if isinstance(row, HeritageObject):
        _put(row, object_access(row.record or {}))
    elif isinstance(row, Scan):
        _put(row, scan_access(session, row.id, row.visibility, row.embargo_until))
    elif isinstance(row, Job):
        kind = JOB_KINDS.get(row.kind)
        if row.owner_key_id is not None or (kind is not None and kind.owned_by_requester):
            _put(row, Access(PRIVATE))
        else:
            _put(row, _access_of(session, Scan, row.scan_id))
    elif isinstance(row, JobFile):
        job = _held(session, Job, row.job_id)
        job_access = job.access if job is not None else _access_of(session, Job, row.job_id)
        if job is not None:
            row.owner_key_id = job.owner_key_id
        elif row.owner_key_id is None and row.job_id is not None:
            owner = select(_jobs.c.owner_key_id).where(_jobs.c.id == row.job_id)
            row.owner_key_id = session.scalar(owner)
        _put(row, most_restrictive(job_access, own_access(row.visibility, row.embargo_until)))
    elif isinstance(row, AttributeAssignment):
        if row.object_id is not None:
            _put(row, _access_of(session, HeritageObject, row.object_id))
        else:
            _put(row, _access_of(session, Scan, row.scan_id))


# jobs before their files, so a file sees its new job's access
_ORDER = {HeritageObject: 0, Scan: 1, Job: 2, JobFile: 3, AttributeAssignment: 4}


def derive_pending(session: Session) -> None:
    rows = [r for r in (*session.new, *session.dirty) if type(r) in _ORDER]
    with session.no_autoflush:
        for row in sorted(rows, key=lambda r: _ORDER[type(r)]):
            _derive(session, row)


def refresh_scans(session: Session, scan_ids: Iterable[str]) -> None:
    """Re-derive these scans (their objects or own setting changed), then everything that
    inherits from them: their service-run jobs, those jobs' files, the guesses about them."""
    session.flush()
    for scan_id in dict.fromkeys(scan_ids):
        row = session.execute(
            select(_scans.c.visibility, _scans.c.embargo_until).where(_scans.c.id == scan_id)
        ).first()
        if row is None:
            continue
        access = scan_access(session, scan_id, row[0], row[1])
        _set(session, _scans, _scans.c.id == scan_id, access)
        _set(session, _guesses, _guesses.c.scan_id == scan_id, access)
        service_jobs = (_jobs.c.scan_id == scan_id) & _jobs.c.owner_key_id.is_(None)
        _set(session, _jobs, service_jobs, access)
        files = session.execute(
            select(_files.c.job_id, _files.c.name, _files.c.visibility, _files.c.embargo_until)
            .join(_jobs, _jobs.c.id == _files.c.job_id)
            .where(service_jobs)
        ).all()
        for job_id, name, visibility, embargo in files:
            file_access = most_restrictive(access, own_access(visibility, embargo))
            where = (_files.c.job_id == job_id) & (_files.c.name == name)
            _set(session, _files, where, file_access)
    session.expire_all()  # the ORM rows in the session now read the new columns


def refresh_about_object(session: Session, object_id: str, scan_ids: Iterable[str]) -> None:
    """After an object's record or scan links changed: the guesses about it and the scans it
    was or is linked to (``scan_ids``: both)."""
    session.flush()
    _set(
        session,
        _guesses,
        _guesses.c.object_id == object_id,
        _access_of(session, HeritageObject, object_id),
    )
    refresh_scans(session, scan_ids)


def release_embargoes(session: Session) -> list[tuple[str, str]]:
    """Re-derive every row whose embargo has ended (reads show it at once; this makes the
    stored levels and the store's datasets follow): the subjects whose graphs must be pushed
    again, as (graph kind, id). The caller commits."""
    now = utcnow()
    due = (_objects.c.access_level > 0) & (_objects.c.public_from <= now)
    changed: list[tuple[str, str]] = []
    ended = session.execute(select(_objects.c.id, _objects.c.record).where(due)).all()
    for object_id, record in ended:
        _set(session, _objects, _objects.c.id == object_id, object_access(record or {}))
        scans = list(
            session.scalars(select(_links.c.scan_id).where(_links.c.object_id == object_id))
        )
        refresh_about_object(session, object_id, scans)
        changed += [(OBJECT, object_id), *((SCAN, s) for s in scans)]
    scans_due = (_scans.c.access_level > 0) & (_scans.c.public_from <= now)
    files_due = (_files.c.access_level > 0) & (_files.c.public_from <= now)
    scans = list(session.scalars(select(_scans.c.id).where(scans_due)))
    scans += session.scalars(
        select(_jobs.c.scan_id).join(_files, _files.c.job_id == _jobs.c.id).where(files_due)
    )
    refresh_scans(session, [s for s in scans if s is not None])
    changed += [(SCAN, s) for s in scans if s is not None]
    return list(dict.fromkeys(changed))


def _set(session: Session, table: Any, where: Any, access: Access) -> None:
    session.execute(
        update(table).where(where).values(access_level=access.level, public_from=access.public_from)
    )
