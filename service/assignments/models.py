from __future__ import annotations

import uuid
from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import ForeignKey, String
from sqlalchemy.orm import Mapped, mapped_column

from service.access.gate import Gated
from service.db import Base, utcnow


class ReviewStatus(StrEnum):
    pending = "pending"
    accepted = "accepted"  # a curator made it a curated statement of the record
    rejected = "rejected"


class AttributeAssignment(Gated, Base):
    """A machine's guess about an object or a scan (an E13 Attribute Assignment): never a
    fact until a curator accepts it."""

    __tablename__ = "attribute_assignments"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=lambda: str(uuid.uuid4()))
    object_id: Mapped[str | None] = mapped_column(
        ForeignKey("objects.id", ondelete="CASCADE"), index=True
    )
    scan_id: Mapped[str | None] = mapped_column(
        ForeignKey("scans.id", ondelete="CASCADE"), index=True
    )
    facet: Mapped[str] = mapped_column(String(16))  # patterns, motifs or style
    term: Mapped[str] = mapped_column(String(64))  # a vocabulary slug
    confidence: Mapped[float]
    method: Mapped[str] = mapped_column(String(64))
    neighbours: Mapped[list[Any]] = mapped_column(default=list)  # scan ids that voted
    # the vote, the neighbours' distances, the method's version (schemas.Evidence); NULL on
    # guesses made before it was kept
    evidence: Mapped[dict[str, Any] | None] = mapped_column(default=dict)
    status: Mapped[str] = mapped_column(String(16), index=True, default=ReviewStatus.pending)
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    reviewed_at: Mapped[datetime | None]
    reviewed_by: Mapped[str | None] = mapped_column(String(36))  # the curator's key id
