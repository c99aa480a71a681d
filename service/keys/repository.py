from __future__ import annotations

from collections.abc import Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session

from service.db import fetch_page
from service.keys.models import ApiKey, AuditEntry


class KeyRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, key: ApiKey) -> ApiKey:
        self.session.add(key)
        self.session.flush()
        return key

    def by_secret_hash(self, secret_sha256: str) -> ApiKey | None:
        return self.session.scalar(select(ApiKey).where(ApiKey.secret_sha256 == secret_sha256))

    def get(self, key_id: str) -> ApiKey | None:
        return self.session.get(ApiKey, key_id)

    def list(self) -> Sequence[ApiKey]:
        return self.session.scalars(select(ApiKey).order_by(ApiKey.created_at)).all()

    def audit_page(
        self, *, key_id: str | None, limit: int, offset: int
    ) -> tuple[Sequence[AuditEntry], int]:
        """Audit entries, newest first, and how many there are."""
        query = select(AuditEntry)
        if key_id is not None:
            query = query.where(AuditEntry.key_id == key_id)
        return fetch_page(self.session, query, AuditEntry.id.desc(), limit=limit, offset=offset)
