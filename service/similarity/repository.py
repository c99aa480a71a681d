"""The similarity domain's queries: stored descriptors, who digitises what, which neighbours
carry curated labels, and which guesses were made before."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from service.assignments.models import AttributeAssignment, ReviewStatus
from service.objects.models import HeritageObject, ObjectScan
from service.scans.models import Scan
from service.similarity.models import ScanFeatures


class FeaturesRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    # --- descriptors -----------------------------------------------------------------------

    def get(self, scan_id: str) -> ScanFeatures | None:
        return self.session.get(ScanFeatures, scan_id)

    def put(
        self, scan_id: str, job_id: str, descriptors: dict[str, list[float]],
        flat_boundary_fraction: float, best_view_sha256: str,
    ) -> ScanFeatures:  # fmt: skip
        row = self.get(scan_id)
        if row is None:
            row = ScanFeatures(scan_id=scan_id)
            self.session.add(row)
        row.job_id, row.descriptors = job_id, descriptors
        row.flat_boundary_fraction = flat_boundary_fraction
        row.best_view_sha256 = best_view_sha256
        self.session.flush()
        return row

    def stamp(self) -> tuple[Any, ...]:
        """(row count, latest update): changes whenever any scan's features do."""
        query = select(func.count(), func.max(ScanFeatures.updated_at)).select_from(ScanFeatures)
        return tuple(self.session.execute(query).one())

    def vectors(self, key: str) -> list[tuple[str, list[float], str]]:
        """(scan id, the descriptor under ``key``, best-view hash) of every analysed scan that
        has that descriptor, by scan id; one key of the JSON map, extracted by the database."""
        rows = self.session.execute(
            select(
                ScanFeatures.scan_id, ScanFeatures.descriptors[key], ScanFeatures.best_view_sha256
            ).order_by(ScanFeatures.scan_id)
        ).all()
        # a scan analysed before this descriptor was registered is not ranked by it
        return [(row[0], row[1], row[2]) for row in rows if row[1] is not None]

    # --- objects and labels ----------------------------------------------------------------

    def scan_exists(self, scan_id: str) -> bool:
        return self.session.get(Scan, scan_id) is not None

    def heritage_object(self, object_id: str) -> HeritageObject | None:
        return self.session.get(HeritageObject, object_id)

    def objects_of(self, scan_ids: Sequence[str]) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        links = self.session.execute(
            select(ObjectScan.scan_id, ObjectScan.object_id)
            .join(HeritageObject, HeritageObject.id == ObjectScan.object_id)  # those one may see
            .where(ObjectScan.scan_id.in_(scan_ids))
        )
        for scan, obj in links:
            out.setdefault(scan, []).append(obj)
        return out

    def analysed_scans_of(self, object_id: str) -> Sequence[str]:
        return self.session.scalars(
            select(ObjectScan.scan_id)
            .join(ScanFeatures, ScanFeatures.scan_id == ObjectScan.scan_id)
            .where(ObjectScan.object_id == object_id)
        ).all()

    def curated_patterns(self) -> dict[str, list[str]]:
        """Every analysed scan of an object whose record carries curated patterns: scan id ->
        the patterns (a scan of several objects gets the union)."""
        rows = self.session.execute(
            select(ObjectScan.scan_id, HeritageObject.record)
            .join(HeritageObject, HeritageObject.id == ObjectScan.object_id)
            .join(ScanFeatures, ScanFeatures.scan_id == ObjectScan.scan_id)
        ).all()
        out: dict[str, list[str]] = {}
        for scan_id, record in rows:
            patterns = (record or {}).get("patterns") or []
            for pattern in patterns:
                if pattern not in out.setdefault(scan_id, []):
                    out[scan_id].append(pattern)
        return {scan_id: patterns for scan_id, patterns in out.items() if patterns}

    def labels_stamp(self) -> tuple[Any, ...]:
        """(objects, latest record change, links): changes whenever a curated label can."""
        objects = select(func.count(), func.max(HeritageObject.updated_at)).select_from(
            HeritageObject
        )
        links = select(func.count()).select_from(ObjectScan)
        return (*self.session.execute(objects).one(), self.session.scalar(links))

    def labelled_neighbours(
        self, scan_id: str, own_objects: set[str]
    ) -> list[tuple[ScanFeatures, dict[str, object]]]:
        """Analysed scans of other objects whose records carry curated patterns or style."""
        rows = self.session.execute(
            select(ScanFeatures, HeritageObject)
            .join(ObjectScan, ObjectScan.scan_id == ScanFeatures.scan_id)
            .join(HeritageObject, HeritageObject.id == ObjectScan.object_id)
            .where(ScanFeatures.scan_id != scan_id)
        ).all()
        out = []
        for features, obj in rows:
            if obj.id in own_objects:
                continue
            record = dict(obj.record)
            if record.get("patterns") or record.get("style"):
                out.append((features, record))
        return out

    # --- guesses -------------------------------------------------------------------------

    def guessed_before(self, facet: str, term: str, scan_id: str, object_id: str | None) -> bool:
        """A guess of ``term`` for ``facet`` about this scan or object exists (any status)."""
        about = AttributeAssignment.scan_id == scan_id
        if object_id:
            about = about | (AttributeAssignment.object_id == object_id)
        query = select(AttributeAssignment.id).where(
            AttributeAssignment.facet == facet, AttributeAssignment.term == term, about
        )
        return self.session.scalar(query.limit(1)) is not None

    def pending_about(self, object_id: str) -> list[AttributeAssignment]:
        """Pending guesses about the object or any of its scans, most confident first."""
        scans = list(
            self.session.scalars(
                select(ObjectScan.scan_id).where(ObjectScan.object_id == object_id)
            )
        )
        query = select(AttributeAssignment).where(
            AttributeAssignment.status == ReviewStatus.pending,
            (AttributeAssignment.object_id == object_id)
            | (AttributeAssignment.scan_id.in_(scans) if scans else False),
        )
        return list(
            self.session.scalars(
                query.order_by(AttributeAssignment.confidence.desc(), AttributeAssignment.id)
            )
        )
