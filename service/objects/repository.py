from __future__ import annotations

from collections.abc import Iterable, Sequence

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from service.access.inherit import refresh_about_object, refresh_scans
from service.db import fetch_page
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan, ScanStatus


class ObjectRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, obj: HeritageObject) -> HeritageObject:
        self.session.add(obj)
        self.session.flush()
        return obj

    def get(self, object_id: str) -> HeritageObject | None:
        return self.session.get(HeritageObject, object_id)

    def by_accession(self, accession_ids: Iterable[str]) -> dict[str, HeritageObject]:
        ids = list(accession_ids)
        if not ids:
            return {}
        rows = self.session.scalars(
            select(HeritageObject).where(HeritageObject.accession_id.in_(ids))
        )
        return {row.accession_id: row for row in rows}

    def existing_ids(self, object_ids: Iterable[str]) -> dict[str, str]:
        """id -> kind of the given objects that exist."""
        ids = list(object_ids)
        if not ids:
            return {}
        rows = self.session.execute(
            select(HeritageObject.id, HeritageObject.kind).where(HeritageObject.id.in_(ids))
        )
        return dict(rows.tuples().all())

    def existing_scan_ids(self, scan_ids: Iterable[str]) -> set[str]:
        ids = list(scan_ids)
        if not ids:
            return set()
        return set(self.session.scalars(select(Scan.id).where(Scan.id.in_(ids))))

    def made_from_this(self, object_id: str) -> list[str]:
        return list(
            self.session.scalars(
                select(HeritageObject.id).where(HeritageObject.made_from_id == object_id)
            )
        )

    def first_ready_scans(self, object_ids: Sequence[str]) -> dict[str, str]:
        """Each object's first ready scan (by id) that the session's viewer may see."""
        if not object_ids:
            return {}
        rows = self.session.execute(
            select(ObjectScan.object_id, ObjectScan.scan_id)
            .join(Scan, Scan.id == ObjectScan.scan_id)
            .where(ObjectScan.object_id.in_(object_ids), Scan.status == ScanStatus.ready)
            .order_by(ObjectScan.object_id, ObjectScan.scan_id)
        )
        first: dict[str, str] = {}
        for object_id, scan_id in rows:
            first.setdefault(object_id, scan_id)
        return first

    def objects_of_scan(self, scan_id: str) -> list[str]:
        return list(
            self.session.scalars(select(ObjectScan.object_id).where(ObjectScan.scan_id == scan_id))
        )

    def set_scans(self, object_id: str, scan_ids: Iterable[str]) -> None:
        """Link exactly these scans; then the object's access reaches them and the guesses
        about it (and leaves the scans it no longer digitises)."""
        before = self.objects_scans(object_id)
        wanted = list(dict.fromkeys(scan_ids))
        self.session.execute(delete(ObjectScan).where(ObjectScan.object_id == object_id))
        self.session.add_all(ObjectScan(object_id=object_id, scan_id=s) for s in wanted)
        refresh_about_object(self.session, object_id, [*before, *wanted])

    def objects_scans(self, object_id: str) -> list[str]:
        return list(
            self.session.scalars(
                select(ObjectScan.scan_id).where(ObjectScan.object_id == object_id)
            )
        )

    def page(
        self, *, kind: str | None, limit: int, offset: int, accession: str | None = None
    ) -> tuple[Sequence[HeritageObject], int]:
        query = select(HeritageObject)
        if kind:
            query = query.where(HeritageObject.kind == kind)
        if accession is not None:
            query = query.where(HeritageObject.accession_id == accession)
        return fetch_page(
            self.session,
            query,
            HeritageObject.created_at.desc(),
            HeritageObject.id,
            limit=limit,
            offset=offset,
        )

    def delete(self, obj: HeritageObject) -> None:
        scans = self.objects_scans(obj.id)
        self.session.delete(obj)
        self.session.flush()
        refresh_scans(self.session, scans)  # they no longer inherit from it
