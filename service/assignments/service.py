"""Machine guesses and their review: accepting one writes it into the record as curated."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from sqlalchemy.orm import Session

from ontology.records import ObjectRecord
from ontology.vocabulary import concept
from service.access.gate import hidden_ids
from service.assignments.models import AttributeAssignment, ReviewStatus
from service.assignments.repository import AssignmentRepository
from service.assignments.schemas import AssignmentIn
from service.db import utcnow
from service.errors import Conflict, Invalid, NotFound
from service.graphs.kinds import ASSIGNMENT
from service.graphs.repository import OutboxRepository
from service.objects.repository import ObjectRepository
from service.objects.service import ObjectService  # the record write path
from service.scans.models import Scan

SCHEME_OF_FACET = {
    "patterns": "patterns",
    "motifs": "motifs",
    "style": "styles",
    "kind": "object-types",
}


class Reviewed(NamedTuple):
    assignment: AttributeAssignment


class AssignmentService:
    def __init__(self, session: Session, base_iri: str) -> None:
        self.session = session
        self.base = base_iri
        self.assignments = AssignmentRepository(session)
        self.outbox = OutboxRepository(session)

    def unseen_scans(self) -> frozenset[str]:
        """Scans the session's viewer may not see: left out of every guess's evidence."""
        return hidden_ids(self.session, Scan)

    def get(self, assignment_id: str) -> AttributeAssignment:
        found = self.assignments.get(assignment_id)
        if found is None:
            raise NotFound(f"no assignment {assignment_id}")
        return found

    def page(
        self,
        *,
        status: str | None,
        object_id: str | None,
        scan_id: str | None,
        limit: int,
        offset: int,
    ) -> Sequence[AttributeAssignment]:
        return self.assignments.page(
            status=status, object_id=object_id, scan_id=scan_id, limit=limit, offset=offset
        )

    def record(self, guess: AssignmentIn) -> Reviewed:
        if concept(guess.term, SCHEME_OF_FACET[guess.facet]) is None:
            raise Invalid(
                f"{guess.term!r} is not a term of the {SCHEME_OF_FACET[guess.facet]} "
                "scheme (see GET /vocabulary)"
            )
        if guess.object_id and not self.assignments.object_exists(guess.object_id):
            raise Invalid(f"no object {guess.object_id}")
        if guess.scan_id and not self.assignments.scan_exists(guess.scan_id):
            raise Invalid(f"no scan {guess.scan_id}")
        a = self.assignments.add(AttributeAssignment(**guess.model_dump()))
        self.outbox.add(ASSIGNMENT, a.id)
        return Reviewed(a)

    def review(
        self, assignment_id: str, *, accept: bool, reviewer: str, object_id: str | None = None
    ) -> Reviewed:
        """Accept (the term joins the object's record as a curated statement) or reject.
        With ``object_id`` (``/objects/{id}/suggestions/{id}/…``) the guess must be one of
        that object's pending suggestions."""
        if object_id is not None:
            if not self.assignments.object_exists(object_id):
                raise NotFound(f"no object {object_id}")
            found = self.assignments.get(assignment_id)
            if found is None or not self.assignments.is_pending_about(found, object_id):
                raise NotFound(f"object {object_id} has no pending suggestion {assignment_id}")
        a = self.get(assignment_id)
        if a.status != ReviewStatus.pending:
            raise Conflict(f"the assignment was already {a.status}")
        a.status = ReviewStatus.accepted if accept else ReviewStatus.rejected
        a.reviewed_at, a.reviewed_by = utcnow(), reviewer
        self.outbox.add(ASSIGNMENT, a.id)
        if accept:
            target = a.object_id or self._object_of_scan(str(a.scan_id))
            obj = ObjectService(self.session, self.base).get(target)
            data = dict(obj.record)
            if a.facet in ("style", "kind"):
                data[a.facet] = a.term
            else:
                data[a.facet] = sorted({*data.get(a.facet, []), a.term})
            ObjectService(self.session, self.base).replace(
                target, ObjectRecord.model_validate(data)
            )
        return Reviewed(a)

    def _object_of_scan(self, scan_id: str) -> str:
        objects = ObjectRepository(self.session).objects_of_scan(scan_id)
        if len(objects) != 1:
            raise Conflict(
                "the guess is about a scan that digitises "
                f"{len(objects)} objects; link it to one object's record first"
            )
        return objects[0]
