"""Collection records: validate a curator's JSON as CRM linked data, keep it, publish it."""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from typing import Any, NamedTuple

from pydantic import ValidationError
from rdflib import RDF, Graph
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from ontology.mapping import object_iri, record_to_graph
from ontology.namespaces import CRM, HER
from ontology.records import ObjectRecord, withheld_from
from ontology.validation import validate
from service.access.gate import hidden_ids, viewer_of
from service.errors import Conflict, Invalid, NotFound
from service.graphs.kinds import OBJECT
from service.graphs.repository import OutboxRepository
from service.objects.models import HeritageObject
from service.objects.repository import ObjectRepository
from service.scans.models import Scan


class InvalidRecord(Invalid):
    type_slug, title = "invalid-record", "The record does not fit the collection's model"


class Saved(NamedTuple):
    obj: HeritageObject
    record: ObjectRecord


def accession_of(record: ObjectRecord) -> str:
    """The key the collection indexes an object by: its accession id, else its first id."""
    return record.accession_id or record.identifiers[0].value


def merge_patch(target: Any, patch: Any) -> Any:
    """JSON Merge Patch (RFC 7396)."""
    if not isinstance(patch, dict):
        return patch
    result = dict(target) if isinstance(target, dict) else {}
    for key, value in patch.items():
        if value is None:
            result.pop(key, None)
        else:
            result[key] = merge_patch(result.get(key), value)
    return result


class ObjectService:
    def __init__(self, session: Session, base_iri: str) -> None:
        self.session = session
        self.objects = ObjectRepository(session)
        self.outbox = OutboxRepository(session)
        self.base = base_iri

    def get(self, object_id: str) -> HeritageObject:
        obj = self.objects.get(object_id)
        if obj is None:
            raise NotFound(f"no object {object_id}")
        return obj

    def shown(self, obj: HeritageObject) -> ObjectRecord:
        """The record as the session's viewer may see it: the fields it withholds from them
        left out, and only the scans they may see listed."""
        return self.shown_many([obj])[0]

    def shown_many(self, objs: Sequence[HeritageObject]) -> list[ObjectRecord]:
        """`shown` for a page of objects, with one read of the scans they list."""
        viewer = viewer_of(self.session)
        if viewer is None or viewer.sees_everything:
            return [ObjectRecord.model_validate(obj.record) for obj in objs]
        records = [
            ObjectRecord.model_validate(withheld_from(obj.record, viewer.level)) for obj in objs
        ]
        listed = {link.scan for record in records for link in record.scans}
        unseen = hidden_ids(self.session, Scan, among=listed)
        sources = {record.made_from for record in records if record.made_from}
        unseen |= hidden_ids(self.session, HeritageObject, among=sources)  # ids are distinct
        return [
            record
            if not (record.made_from in unseen or any(s.scan in unseen for s in record.scans))
            else record.model_copy(
                update={
                    "scans": [link for link in record.scans if link.scan not in unseen],
                    "made_from": None if record.made_from in unseen else record.made_from,
                }
            )
            for record in records
        ]

    def graph(self, obj: HeritageObject) -> Graph:
        return record_to_graph(self.shown(obj), base=self.base, object_id=obj.id)

    def page(
        self, *, kind: str | None, limit: int, offset: int, accession: str | None = None
    ) -> tuple[Sequence[HeritageObject], int]:
        return self.objects.page(kind=kind, limit=limit, offset=offset, accession=accession)

    def check(self, record: ObjectRecord, object_id: str) -> Graph:
        """The record's graph, if it conforms to the shapes; else InvalidRecord with the report."""
        graph = record_to_graph(record, base=self.base, object_id=object_id)
        data = Graph()
        data += graph
        # References resolve only to rows that exist: a dangling one stays untyped and
        # the shapes report it.
        if record.made_from:
            kinds = self.objects.existing_ids([record.made_from])
            if record.made_from in kinds:
                source = object_iri(self.base, record.made_from)
                data.add((source, RDF.type, CRM["E22_Human-Made_Object"]))
                # its kind, so the shapes can check the production chain (her:madeFromKind)
                data.add((source, CRM.P2_has_type, HER[kinds[record.made_from]]))
        report = validate(data)
        if not report.conforms:
            raise InvalidRecord(
                f"{len(report.results)} problem(s): "
                + "; ".join(str(r["message"]) for r in report.results[:5]),
                shacl=report.results,
            )
        missing = {s.scan for s in record.scans} - self.objects.existing_scan_ids(
            s.scan for s in record.scans
        )
        if missing:
            raise InvalidRecord(f"unknown scan(s): {', '.join(sorted(missing))}")
        return graph

    def create(self, record: ObjectRecord, object_id: str | None = None) -> Saved:
        object_id = object_id or str(uuid.uuid4())
        self.check(record, object_id)
        obj = HeritageObject(
            id=object_id,
            kind=record.kind,
            title=record.title,
            accession_id=accession_of(record),
            made_from_id=record.made_from,
            record=_dump(record),
        )
        try:
            self.objects.add(obj)
        except IntegrityError:
            self.session.rollback()
            raise Conflict(f"an object with accession id {obj.accession_id!r} exists") from None
        self.objects.set_scans(obj.id, (s.scan for s in record.scans))
        self.outbox.add(OBJECT, obj.id)  # pushed after the commit
        return Saved(obj, record)

    def replace(self, object_id: str, record: ObjectRecord) -> Saved:
        obj = self.get(object_id)
        if record.made_from == object_id:
            raise InvalidRecord("an object cannot be made from itself")
        self.check(record, object_id)
        obj.kind, obj.title, obj.record = record.kind, record.title, _dump(record)
        obj.accession_id = accession_of(record)
        obj.made_from_id = record.made_from
        obj.version += 1
        try:
            self.session.flush()
        except IntegrityError:
            self.session.rollback()
            raise Conflict(f"an object with accession id {obj.accession_id!r} exists") from None
        self.objects.set_scans(obj.id, (s.scan for s in record.scans))
        self.outbox.add(OBJECT, obj.id)  # pushed after the commit
        return Saved(obj, record)

    def patch(self, object_id: str, patch: dict[str, Any]) -> Saved:
        obj = self.get(object_id)
        try:
            record = ObjectRecord.model_validate(merge_patch(obj.record, patch))
        except ValidationError as exc:
            raise InvalidRecord(
                f"the patched record is not valid: {exc.errors()[0]['msg']}",
                errors=exc.errors(include_url=False, include_context=False),
            ) from None
        return self.replace(object_id, record)

    def delete(self, object_id: str) -> None:
        obj = self.get(object_id)
        dependants = self.objects.made_from_this(object_id)
        if dependants:
            raise Conflict(
                f"{len(dependants)} object(s) were made from this one; delete or "
                f"re-point them first",
                made_from_this=dependants,
            )
        self.objects.delete(obj)
        self.outbox.add(OBJECT, object_id)


def _dump(record: ObjectRecord) -> dict[str, Any]:
    return record.model_dump(mode="json", exclude_defaults=True)
