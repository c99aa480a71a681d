from __future__ import annotations

from collections.abc import Iterable, Sequence
from datetime import datetime

from sqlalchemy import delete, func, select, update
from sqlalchemy.orm import Session

from service.db import fetch_page
from service.objects.models import GraphOutbox, HeritageObject, ObjectScan
from service.scans.models import Scan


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

    def objects_of_scan(self, scan_id: str) -> list[str]:
        return list(
            self.session.scalars(select(ObjectScan.object_id).where(ObjectScan.scan_id == scan_id))
        )

    def set_scans(self, object_id: str, scan_ids: Iterable[str]) -> None:
        self.session.execute(delete(ObjectScan).where(ObjectScan.object_id == object_id))
        self.session.add_all(
            ObjectScan(object_id=object_id, scan_id=s) for s in dict.fromkeys(scan_ids)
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
        self.session.delete(obj)
        self.session.flush()


class OutboxRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, subject_kind: str, subject_id: str) -> GraphOutbox:
        entry = GraphOutbox(subject_kind=subject_kind, subject_id=subject_id)
        self.session.add(entry)
        self.session.flush()
        return entry

    def pending(
        self,
        limit: int = 500,
        *,
        created_before: datetime | None = None,
        due_at: datetime | None = None,
    ) -> Sequence[GraphOutbox]:
        """Live entries, oldest first: not dead, and (with ``due_at``) past their backoff."""
        query = select(GraphOutbox).where(GraphOutbox.dead_at.is_(None))
        if created_before is not None:
            query = query.where(GraphOutbox.created_at < created_before)
        if due_at is not None:
            query = query.where(
                (GraphOutbox.next_attempt_at.is_(None)) | (GraphOutbox.next_attempt_at <= due_at)
            )
        return self.session.scalars(query.order_by(GraphOutbox.id).limit(limit)).all()

    def dead(self, limit: int = 500) -> Sequence[GraphOutbox]:
        query = select(GraphOutbox).where(GraphOutbox.dead_at.is_not(None))
        return self.session.scalars(query.order_by(GraphOutbox.id).limit(limit)).all()

    def revive(self) -> int:
        """Make every dead entry live again, due at once; returns how many."""
        result = self.session.execute(
            update(GraphOutbox)
            .where(GraphOutbox.dead_at.is_not(None))
            .values(dead_at=None, next_attempt_at=None, attempts=0)
        )
        return int(result.rowcount)  # type: ignore[attr-defined]

    def get_many(self, ids: Iterable[int]) -> Sequence[GraphOutbox]:
        return self.session.scalars(select(GraphOutbox).where(GraphOutbox.id.in_(list(ids)))).all()

    def done(self, subject_kind: str, subject_id: str, up_to_id: int) -> None:
        """Drop entries for the subject written before (or at) the one just replayed."""
        self.session.execute(
            delete(GraphOutbox).where(
                GraphOutbox.subject_kind == subject_kind,
                GraphOutbox.subject_id == subject_id,
                GraphOutbox.id <= up_to_id,
            )
        )

    def count(self) -> int:
        """Live (not dead) entries."""
        query = select(func.count()).select_from(GraphOutbox).where(GraphOutbox.dead_at.is_(None))
        return self.session.scalar(query) or 0

    def counts(self) -> dict[str, int]:
        """``{"pending": live entries, "dead": dead letters}``."""
        dead = GraphOutbox.dead_at.is_not(None)
        rows = self.session.execute(select(dead, func.count()).group_by(dead)).all()
        found = {bool(is_dead): int(n) for is_dead, n in rows}
        return {"pending": found.get(False, 0), "dead": found.get(True, 0)}
