from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import NamedTuple

from pydantic import ValidationError
from rdflib import Graph
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from service.access.gate import viewer_of
from service.access.inherit import refresh_scans
from service.access.levels import PRIVATE, Visibility, embargo_end
from service.blobs import BlobStore
from service.db import after_commit
from service.errors import (
    Conflict,
    Invalid,
    InvalidMesh,
    NotFound,
    StorageUnavailable,
    UnsupportedMediaType,
)
from service.graphs.build import build_graph
from service.graphs.kinds import OBJECT, SCAN
from service.graphs.repository import OutboxRepository
from service.jobs.dispatch import JobDispatcher
from service.jobs.kinds import ANALYSIS, INGEST
from service.jobs.models import Job, JobStatus
from service.jobs.repository import JobRepository
from service.jobs.service import JobService
from service.objects.repository import ObjectRepository
from service.rights import licence_headers, rights_of_scan
from service.scans.models import Scan, ScanStatus
from service.scans.repository import ScanRepository
from service.scans.schemas import ScanPatch
from service.scans.upload import ReceivedUpload
from service.settings import Settings
from workers.geometry.mesh_io import (
    MeshFormatError,
    UnsupportedFormatError,
    format_from_filename,
    sniff,
)
from workers.geometry.units import DECLARABLE_UNITS
from workers.geometry.up_axis import UP_AXES, UP_AXIS_CHOICES

log = logging.getLogger(__name__)
KNOWN_UNITS = DECLARABLE_UNITS
#: the text fields of a scan upload, besides the file
UPLOAD_FIELDS = frozenset(
    {"units", "up_axis", "visibility", "embargo_until", "licence", "rights_holder", "credit_line"}
)


def _same_units(existing: Scan, units: str | None) -> None:
    """The same bytes again with other units: a 409, not the old units kept silently."""
    if units is not None and units != existing.declared_units:
        raise Conflict(
            f"these bytes are scan {existing.id}, uploaded with units "
            f"{existing.declared_units or 'unknown'}; to change them send "
            f'PATCH /scans/{existing.id} {{"units": "{units}"}}',
            scan_id=existing.id,
            declared_units=existing.declared_units,
        )


def upload_settings(fields: dict[str, str]) -> ScanPatch:
    """The upload form's visibility, embargo and rights as a scan patch; 422 when invalid."""
    given: dict[str, object] = {
        k: fields[k] for k in ("visibility", "embargo_until") if fields.get(k)
    }
    if fields.get("licence"):
        given["rights"] = {
            "licence": fields["licence"],
            **({"holder": fields["rights_holder"]} if fields.get("rights_holder") else {}),
            **({"credit_line": fields["credit_line"]} if fields.get("credit_line") else {}),
        }
    elif fields.get("rights_holder") or fields.get("credit_line"):
        raise Invalid("a rights holder or credit line needs a licence")
    if not given:
        return ScanPatch.model_construct()  # nothing set: inherit, no rights
    try:
        patch = ScanPatch.model_validate(given)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        raise Invalid(f"{where}: {first['msg']}") from None
    if patch.embargo_until is not None and patch.visibility in (None, "public"):
        raise Invalid("an embargo needs visibility restricted or private until then")
    return patch


def ready_scan(session: Session, scan_id: str, *, to: str) -> Scan:
    """The scan, ingested and with a surface, for a job that will ``to`` it ("cut", "make"):
    404 when it does not exist, 409 while it is not ready or has no faces."""
    scan = session.get(Scan, scan_id)
    if scan is None:
        raise NotFound(f"no scan {scan_id}")
    if scan.status != ScanStatus.ready or not scan.mesh_report:
        raise Conflict(f"scan {scan_id} is {scan.status}; only ingested scans can be {to}")
    if int(scan.mesh_report.get("face_count", 0)) == 0:
        raise Conflict(f"scan {scan_id} has no faces (a point cloud): there is no surface")
    return scan


class CheckedUpload(NamedTuple):
    format: str
    access: ScanPatch  # the upload's visibility, embargo and rights


class Registered(NamedTuple):
    scan: Scan
    created: bool
    ingest_job: Job | None


class ScanService:
    def __init__(
        self,
        session: Session,
        blobs: BlobStore,
        settings: Settings,
        dispatcher: JobDispatcher | None,
    ) -> None:
        self.session = session
        self.scans = ScanRepository(session)
        self.blobs = blobs
        self.settings = settings
        self.jobs = JobService(session, dispatcher, settings)

    def check_upload(self, upload: ReceivedUpload) -> CheckedUpload:
        """The format of a received mesh and its visibility and rights, after the quick
        checks (fields, units, extension, empty, sniffed header); on any problem the staged
        file is removed and a 4xx raised."""
        staged = upload.staged
        try:
            units = upload.fields.get("units") or None
            if units is not None and units not in KNOWN_UNITS:
                raise Invalid(f"units must be one of {', '.join(KNOWN_UNITS)}, not {units!r}")
            up_axis = upload.fields.get("up_axis") or None
            if up_axis is not None and up_axis not in UP_AXIS_CHOICES:
                raise Invalid(
                    f"up_axis must be one of {', '.join(UP_AXES)} or auto, not {up_axis!r}"
                )
            unknown = set(upload.fields) - UPLOAD_FIELDS
            if unknown:
                raise Invalid(
                    f"unknown form field(s) {', '.join(sorted(unknown))}; a scan upload takes "
                    f"{', '.join(sorted(UPLOAD_FIELDS | {'file'}))}"
                )
            access = upload_settings(upload.fields)
            try:
                fmt = format_from_filename(upload.filename)
            except UnsupportedFormatError as exc:
                raise UnsupportedMediaType(str(exc)) from None
            if staged.size == 0:
                raise InvalidMesh("the file is empty")
            try:
                sniff(staged.path, fmt)
            except MeshFormatError as exc:
                raise InvalidMesh(str(exc)) from None
        except BaseException:
            staged.discard()
            raise
        return CheckedUpload(fmt, access)

    def register_upload(self, upload: ReceivedUpload, *, analyse: bool = False) -> Registered:
        """Check a received file, store it once, and queue its ingest (and its analysis
        after it when ``analyse``, whatever the ingest default).

        The one service method that commits: the blob is moved into place first and must be
        removed again if the rows cannot be committed, so the commit and its undo belong
        together here. Whatever goes wrong, the staged file is removed and no row is left
        half-written.
        """
        staged = upload.staged
        fmt, access = self.check_upload(upload)
        units = upload.fields.get("units") or None
        up_axis = upload.fields.get("up_axis") or None
        try:
            existing = self.scans.by_sha256(staged.sha256)
            if existing is not None:
                _same_units(existing, units)
                return Registered(existing, False, self._ingest_job(existing))
            try:
                blob_is_new = staged.commit()
            except OSError as exc:  # the blob store's disk: full, read-only, not ours
                raise StorageUnavailable.of(exc) from None
            try:
                scan = self.scans.add(
                    Scan(
                        sha256=staged.sha256,
                        filename=upload.filename,
                        format=fmt,
                        size_bytes=staged.size,
                        declared_units=units,
                        up_axis=None if up_axis == "auto" else up_axis,
                        status=ScanStatus.pending,
                        visibility=access.visibility,
                        embargo_until=embargo_end(access.embargo_until),
                        rights=access.rights.model_dump(mode="json") if access.rights else None,
                    )
                )
                job = self.jobs.create(
                    INGEST.name, scan_id=scan.id, params={"analyse": True} if analyse else None
                )
                OutboxRepository(self.session).add(SCAN, scan.id)  # pushed after the commit
                self.session.commit()
            except IntegrityError:
                # Someone stored the same bytes a moment ago: theirs is the scan.
                self.session.rollback()
                existing = self.scans.by_sha256(staged.sha256)
                if existing is None:
                    raise
                _same_units(existing, units)
                return Registered(existing, False, self._ingest_job(existing))
            except BaseException:
                self.session.rollback()
                if blob_is_new:
                    self.blobs.delete(staged.sha256)
                raise
            return Registered(scan, True, job)
        finally:
            staged.discard()

    def _ingest_job(self, scan: Scan) -> Job | None:
        return JobRepository(self.session).latest_for_scan(scan.id, INGEST.name)

    def get(self, scan_id: str) -> Scan:
        scan = self.scans.get(scan_id)
        if scan is None:
            raise NotFound(f"no scan {scan_id}")
        return scan

    def licence_headers(self, scan: Scan) -> dict[str, str]:
        return licence_headers(rights_of_scan(self.session, scan))

    def graph(self, scan_id: str) -> Graph:
        """The scan's CRMdig graph as the session's viewer may see it (the files derived from
        it that they may see)."""
        viewer = viewer_of(self.session)
        level = PRIVATE if viewer is None else viewer.level
        return build_graph(self.session, self.settings.base_iri, SCAN, scan_id, level) or Graph()

    def get_with_ingest_job(self, scan_id: str) -> tuple[Scan, Job | None]:
        scan = self.get(scan_id)
        return scan, self._ingest_job(scan)

    def page(
        self, *, status: str | None, fmt: str | None, limit: int, offset: int
    ) -> tuple[Sequence[Scan], int]:
        return self.scans.page(status=status, fmt=fmt, limit=limit, offset=offset)

    def set_up_axis(self, scan_id: str, up_axis: str) -> Job | None:
        """Set (or, with ``"auto"``, clear) the curator's up axis. If it changed and the scan
        was analysed before, a new analysis is queued (published once the caller commits) so
        its pictures are drawn upright; that job is returned."""
        scan = self.get(scan_id)
        wanted = None if up_axis == "auto" else up_axis
        if wanted == scan.up_axis:
            return None
        scan.up_axis = wanted
        jobs = JobRepository(self.session)
        if scan.status != ScanStatus.ready or jobs.latest_for_scan(scan.id, ANALYSIS.name) is None:
            return None
        return self.jobs.create(ANALYSIS.name, scan_id=scan.id)

    def set_units(self, scan_id: str, units: str) -> Job | None:
        """Declare the coordinates' unit; a change ingests the file again (published once
        the caller commits), which is returned."""
        scan = self.get(scan_id)
        if units == scan.declared_units:
            return None
        scan.declared_units = units
        return self.reingest(scan_id)

    def set_access(self, scan_id: str, patch: ScanPatch) -> None:
        """Set the scan's own visibility, embargo or rights (fields the patch sets; ``null``
        or ``inherit`` clears); what inherits from the scan follows, and its graphs (and its
        objects', which list it) are pushed again for each audience."""
        scan = self.get(scan_id)
        given = patch.model_fields_set
        if "visibility" in given:
            scan.visibility = None if patch.visibility in (None, "inherit") else patch.visibility
        if "embargo_until" in given:
            scan.embargo_until = embargo_end(patch.embargo_until)
        if "rights" in given:
            scan.rights = patch.rights.model_dump(mode="json") if patch.rights else None
        if scan.embargo_until is not None and scan.visibility in (None, Visibility.public):
            raise Invalid("an embargo needs the scan's visibility restricted or private")
        refresh_scans(self.session, [scan.id])
        outbox = OutboxRepository(self.session)
        outbox.add(SCAN, scan.id)
        for object_id in ObjectRepository(self.session).objects_of_scan(scan.id):
            outbox.add(OBJECT, object_id)

    def reingest(self, scan_id: str) -> Job:
        """Queue a fresh ingest (published once the caller commits), or return the one
        already waiting or running."""
        scan = self.get(scan_id)
        current = self._ingest_job(scan)
        if current is not None and current.status in (JobStatus.queued, JobStatus.running):
            return current
        scan.status, scan.reason = ScanStatus.pending, None
        return self.jobs.create(INGEST.name, scan_id=scan.id)

    def delete(self, scan_id: str) -> None:
        """Remove the scan, its jobs and, once the caller commits, every blob nothing else
        uses."""
        scan = self.get(scan_id)
        linked = ObjectRepository(self.session).objects_of_scan(scan_id)
        if linked:
            raise Conflict(
                f"the scan digitises {len(linked)} object(s); remove it from their records first",
                objects=linked,
            )
        hashes = self.scans.blob_hashes_of(scan)
        self.scans.delete(scan)
        OutboxRepository(self.session).add(SCAN, scan_id)  # pushed after the commit
        orphans = hashes - self.scans.hashes_in_use(hashes)

        # Blobs go only after the rows are gone for good; a crash in between leaves an
        # unreferenced blob (harmless, collectable), never a row pointing at nothing.
        def delete_orphans() -> None:
            for sha in orphans:
                self.blobs.delete(sha)

        after_commit(self.session, delete_orphans)
