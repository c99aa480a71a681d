from __future__ import annotations

import uuid
from datetime import datetime
from enum import StrEnum

from sqlalchemy import String
from sqlalchemy.orm import Mapped, mapped_column

from service.db import Base, utcnow


class Role(StrEnum):
    curator = "curator"
    researcher = "researcher"
    fabricator = "fabricator"
    admin = "admin"


class ApiKey(Base):
    """An API key. Only the SHA-256 of the secret is stored; the secret is shown once."""

    __tablename__ = "api_keys"

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=lambda: str(uuid.uuid4()))
    prefix: Mapped[str] = mapped_column(String(16), index=True)
    secret_sha256: Mapped[str] = mapped_column(String(64), unique=True)
    role: Mapped[str] = mapped_column(String(16))
    name: Mapped[str] = mapped_column(String(200), default="")
    created_at: Mapped[datetime] = mapped_column(default=utcnow)
    revoked_at: Mapped[datetime | None]
    #: after this the key is refused (None: it does not expire)
    expires_at: Mapped[datetime | None]
    #: the last time it authenticated a request, to a minute (see KeyService.authenticate)
    last_used_at: Mapped[datetime | None]


class AuditEntry(Base):
    """One write to the API: who (the key, if any, and its role), what (method, path, the
    answer's status) and when. Every POST, PUT, PATCH and DELETE is recorded, refused ones
    too, by :class:`service.audit.AuditMiddleware`."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(primary_key=True, autoincrement=True)
    at: Mapped[datetime] = mapped_column(default=utcnow, index=True)
    key_id: Mapped[str | None] = mapped_column(String(36), index=True)
    role: Mapped[str | None] = mapped_column(String(16))
    method: Mapped[str] = mapped_column(String(8))
    path: Mapped[str] = mapped_column(String(500))
    status: Mapped[int]
