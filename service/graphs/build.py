"""The graph each subject should have in the store now, built from the current rows: an
object's record, a scan with the files derived from it, a machine guess; each as an audience
of a given level may see it (its dataset in the store: docs/access.md)."""

from __future__ import annotations

from datetime import datetime

from rdflib import Graph
from sqlalchemy import select
from sqlalchemy.orm import Session

from ontology.mapping import (
    attribute_assignment_graph,
    derivation_graph,
    file_iri,
    object_iri,
    record_to_graph,
    scan_graph,
    scan_iri,
)
from ontology.namespaces import HER
from ontology.records import ObjectRecord, Rights, withheld_for
from service import __version__
from service.access.gate import visible
from service.access.levels import PRIVATE
from service.assignments.models import AttributeAssignment
from service.db import utcnow
from service.graphs.kinds import ASSIGNMENT, OBJECT
from service.jobs.models import Job, JobFile
from service.objects.models import HeritageObject
from service.scans.models import Scan

__all__ = ["assignment_graph", "build_graph", "derived_file_graph"]


def assignment_graph(
    base: str, a: AttributeAssignment, unseen: frozenset[str] = frozenset()
) -> Graph:
    """``unseen``: scans the audience may not see, left out of the neighbours."""
    target = object_iri(base, a.object_id) if a.object_id else scan_iri(base, str(a.scan_id))
    return attribute_assignment_graph(
        base=base,
        assignment_id=a.id,
        target=target,
        target_is_object=a.object_id is not None,
        facet=a.facet,
        term=HER[a.term],
        confidence=a.confidence,
        method=a.method,
        software_version=__version__,
        when=a.created_at,
        neighbours=[scan_iri(base, s) for s in a.neighbours if s not in unseen],
        status=a.status,  # type: ignore[arg-type]
    )


def build_graph(
    session: Session, base: str, subject_kind: str, subject_id: str, level: int = PRIVATE
) -> Graph | None:
    """The graph the store's dataset for ``level`` (0 anyone, 1 any key, 2 curators) should
    hold for the subject now; None when the subject is gone or that audience may not see it.
    ``session`` has no viewer: the audience is ``level``, whoever runs this."""
    now = utcnow()
    if subject_kind == OBJECT:
        obj = session.get(HeritageObject, subject_id)
        if obj is None or not obj.access.visible_to(level, now):
            return None
        record = withheld_for(ObjectRecord.model_validate(obj.record), level)
        if level < PRIVATE:  # what it names that the audience may not see is left out
            scans = _visible(session, Scan, [link.scan for link in record.scans], level, now)
            source = _visible(session, HeritageObject, [record.made_from or ""], level, now)
            record = record.model_copy(
                update={
                    "scans": [link for link in record.scans if link.scan in scans],
                    "made_from": record.made_from if record.made_from in source else None,
                }
            )
        return record_to_graph(record, base=base, object_id=obj.id)
    if subject_kind == ASSIGNMENT:
        assignment = session.get(AttributeAssignment, subject_id)
        if assignment is None or not assignment.access.visible_to(level, now):
            return None
        seen = _visible(session, Scan, list(assignment.neighbours), level, now)
        unseen = frozenset(assignment.neighbours) - seen
        return assignment_graph(base, assignment, unseen)
    scan = session.get(Scan, subject_id)
    if scan is None or not scan.access.visible_to(level, now):
        return None
    graph = scan_graph(
        base=base,
        scan_id=scan.id,
        filename=scan.filename,
        sha256=scan.sha256,
        media_type=scan.format,
        size_bytes=scan.size_bytes,
        rights=Rights.model_validate(scan.rights) if scan.rights else None,
    )
    derived = session.execute(
        select(Job, JobFile).join(JobFile, JobFile.job_id == Job.id).where(Job.scan_id == scan.id)
    )
    for job, job_file in derived:
        if job_file.access.visible_to(level, now):  # an order's files are its fabricator's
            graph += derived_file_graph(base, job, job_file)
    return graph


def _visible(
    session: Session, model: type[Scan | HeritageObject], ids: list[str], level: int, now: datetime
) -> set[str]:
    if not any(ids):
        return set()
    rows = model.__table__.c
    query = select(rows.id).where(rows.id.in_(ids), visible(rows, level, None, now))
    return set(session.scalars(query))


def derived_file_graph(base: str, job: Job, job_file: JobFile) -> Graph:
    """A job's result file as a D9 Data Object derived from the job's scan by this software."""
    if job.scan_id is None:
        return Graph()
    return derivation_graph(
        base=base,
        source=scan_iri(base, job.scan_id),
        derivative=file_iri(base, job.id, job_file.name),
        job_id=job.id,
        kind=job.kind,
        software_version=__version__,
        label=f"{job.kind}: {job_file.name}",
        when=job.finished_at,
    )
