from __future__ import annotations

import uuid
from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import BigInteger, String, Text
from sqlalchemy.orm import Mapped, mapped_column

from service.access.gate import Gated
from service.db import Base, utcnow


class ScanStatus(StrEnum):
    pending = "pending"  # stored, ingest queued or running
    ready = "ready"  # parsed and described
    rejected = "rejected"  # the file is not a usable mesh; `reason` says why
    failed = "failed"  # ingest could not run to the end; re-run it


class Scan(Gated, Base):
    __tablename__ = "scans"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=lambda: str(uuid.uuid4()))
    sha256: Mapped[str] = mapped_column(String(64), unique=True)
    filename: Mapped[str] = mapped_column(String(255))
    format: Mapped[str] = mapped_column(String(8), index=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16), index=True, default=ScanStatus.pending)
    reason: Mapped[str | None] = mapped_column(Text)
    declared_units: Mapped[str | None] = mapped_column(String(16))
    # "+x" .. "-z" as a curator set it; None: the file's convention or an estimate
    up_axis: Mapped[str | None] = mapped_column(String(2))

    vertex_count: Mapped[int | None] = mapped_column(BigInteger)
    face_count: Mapped[int | None] = mapped_column(BigInteger)
    bbox_min: Mapped[list[Any] | None]
    bbox_max: Mapped[list[Any] | None]
    surface_area: Mapped[float | None]
    is_watertight: Mapped[bool | None]
    component_count: Mapped[int | None]
    has_vertex_colors: Mapped[bool | None]
    units: Mapped[str | None] = mapped_column(String(16))
    mesh_report: Mapped[dict[str, Any] | None]

    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)
    ingested_at: Mapped[datetime | None]
    # the curator's own setting; None: as the scan's objects (`service.access.inherit`)
    visibility: Mapped[str | None] = mapped_column(String(16))
    embargo_until: Mapped[datetime | None]
    rights: Mapped[dict[str, Any] | None]  # ontology.records.Rights as JSON
