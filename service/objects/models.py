from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import ForeignKey, Integer, String
from sqlalchemy.orm import Mapped, mapped_column

from service.access.gate import Gated
from service.db import Base, utcnow


class HeritageObject(Gated, Base):
    """A moulding, mould or buck. The curator's JSON record is the system of record; the
    CRM graph in the triple store is derived from it (and rebuilt from it)."""

    __tablename__ = "objects"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=lambda: str(uuid.uuid4()))
    kind: Mapped[str] = mapped_column(String(32), index=True)
    title: Mapped[str] = mapped_column(String(500))
    accession_id: Mapped[str] = mapped_column(String(200), unique=True)
    made_from_id: Mapped[str | None] = mapped_column(
        ForeignKey("objects.id", ondelete="RESTRICT"), index=True
    )
    record: Mapped[dict[str, Any]]
    version: Mapped[int] = mapped_column(Integer, default=1)
    created_at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    updated_at: Mapped[datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class ObjectScan(Base):
    """Which scans digitise which object (the record's `scans`), kept relationally so a
    deleted scan cannot leave a dangling link."""

    __tablename__ = "object_scans"

    object_id: Mapped[str] = mapped_column(
        ForeignKey("objects.id", ondelete="CASCADE"), primary_key=True
    )
    scan_id: Mapped[str] = mapped_column(
        ForeignKey("scans.id", ondelete="CASCADE"), primary_key=True, index=True
    )
