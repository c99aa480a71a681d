from __future__ import annotations

from datetime import date, datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ontology.records import Rights
from service.access.levels import LEVEL_NAMES, Visibility
from service.scans.models import Scan, ScanStatus
from workers.geometry.units import DECLARABLE_UNITS
from workers.geometry.up_axis import UP_AXES, UP_AXIS_CHOICES


class AccessOut(BaseModel):
    """Who may see a row: ``level``, and when an embargo makes it public."""

    level: Visibility
    public_from: datetime | None = None

    @classmethod
    def of(cls, row: Any) -> AccessOut:
        return cls(level=LEVEL_NAMES[row.access_level or 0], public_from=row.public_from)


class ScanOut(BaseModel):
    id: str
    filename: str
    format: str
    size_bytes: int
    sha256: str
    status: ScanStatus
    reason: str | None
    declared_units: str | None
    up_axis: str | None = Field(
        description="The up axis a curator set; null: the file's convention (glTF: +y) or an "
        "estimate, reported by the analysis as `up_axis`"
    )
    vertex_count: int | None
    face_count: int | None
    bbox_min: list[float] | None
    bbox_max: list[float] | None
    surface_area: float | None
    is_watertight: bool | None
    component_count: int | None
    has_vertex_colors: bool | None
    units: str | None
    mesh_report: dict[str, Any] | None
    created_at: datetime
    ingested_at: datetime | None
    visibility: Visibility | None = Field(
        description="The curator's own setting; null: as the scan's objects (the most "
        "restrictive of them; public without any)"
    )
    embargo_until: datetime | None = Field(description="With `visibility`: public from then")
    access: AccessOut = Field(description="Who may see the scan now, inherited or its own")
    rights: Rights | None = Field(description="The scan's licence, holder and credit line")
    links: dict[str, str]

    @classmethod
    def of(cls, scan: Scan, *, ingest_job_id: str | None = None) -> ScanOut:
        links = {
            "self": f"/scans/{scan.id}",
            "file": f"/scans/{scan.id}/file",
            "jobs": f"/jobs?scan_id={scan.id}",
        }
        if ingest_job_id:
            links["ingest_job"] = f"/jobs/{ingest_job_id}"
        return cls(
            id=scan.id,
            filename=scan.filename,
            format=scan.format,
            size_bytes=scan.size_bytes,
            sha256=scan.sha256,
            status=ScanStatus(scan.status),
            reason=scan.reason,
            declared_units=scan.declared_units,
            up_axis=scan.up_axis,
            vertex_count=scan.vertex_count,
            face_count=scan.face_count,
            bbox_min=scan.bbox_min,
            bbox_max=scan.bbox_max,
            surface_area=scan.surface_area,
            is_watertight=scan.is_watertight,
            component_count=scan.component_count,
            has_vertex_colors=scan.has_vertex_colors,
            units=scan.units,
            mesh_report=scan.mesh_report,
            created_at=scan.created_at,
            ingested_at=scan.ingested_at,
            visibility=Visibility(scan.visibility) if scan.visibility else None,
            embargo_until=scan.embargo_until,
            access=AccessOut.of(scan),
            rights=Rights.model_validate(scan.rights) if scan.rights else None,
            links=links,
        )


class ScanPage(BaseModel):
    items: list[ScanOut]
    total: int
    limit: int
    offset: int


class ScanPatch(BaseModel):
    """What a curator may change on a scan (a JSON merge patch: a field left out is kept,
    ``null`` clears it)."""

    model_config = ConfigDict(extra="forbid")

    up_axis: str | None = Field(
        default=None,
        description="Which way is up in the file; `auto` for the file's convention or the "
        "estimate. A change queues a new analysis, so the pictures are drawn upright.",
        json_schema_extra={"enum": list(UP_AXIS_CHOICES)},
    )
    units: str | None = Field(
        default=None,
        description="The length unit of the coordinates; a change ingests the file again "
        "(its report's units follow)",
        json_schema_extra={"enum": list(DECLARABLE_UNITS)},
    )
    visibility: Visibility | Literal["inherit"] | None = Field(
        default=None, description="Who may see the scan; `inherit` (or null): as its objects"
    )
    embargo_until: date | None = Field(
        default=None, description="Public from this day (with `visibility` restricted/private)"
    )
    rights: Rights | None = Field(default=None, description="Licence, holder, credit line")

    @model_validator(mode="after")
    def _says_something(self) -> ScanPatch:
        if not self.model_fields_set:
            raise ValueError(
                "the patch is empty: set up_axis, units, visibility, embargo_until or rights"
            )
        return self

    @field_validator("units")
    @classmethod
    def _known_units(cls, value: str | None) -> str | None:
        if value is not None and value not in DECLARABLE_UNITS:
            raise ValueError(f"must be one of {', '.join(DECLARABLE_UNITS)}")
        return value

    @field_validator("up_axis")
    @classmethod
    def _known_axis(cls, value: str | None) -> str | None:
        if value is not None and value not in UP_AXIS_CHOICES:
            raise ValueError(f"must be one of {', '.join(UP_AXES)} or auto")
        return value
