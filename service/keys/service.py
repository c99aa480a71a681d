from __future__ import annotations

import hashlib
import secrets
from collections.abc import Sequence
from datetime import datetime, timedelta
from typing import NamedTuple

from sqlalchemy.orm import Session

from service.db import utcnow
from service.errors import Invalid, NotFound, Unauthorized
from service.keys.models import ApiKey, AuditEntry, Role
from service.keys.repository import KeyRepository

KEY_PREFIX = "hk_"
#: a key's last use is recorded to this resolution
LAST_USE_RESOLUTION = timedelta(minutes=1)


class IssuedKey(NamedTuple):
    key: ApiKey
    secret: str  # shown once, never stored


def hash_secret(secret: str) -> str:
    # Keys are 256 random bits, so a fast hash is enough: there is nothing to brute-force.
    return hashlib.sha256(secret.encode()).hexdigest()


class KeyService:
    def __init__(self, session: Session) -> None:
        self.keys = KeyRepository(session)

    def issue(self, role: str, name: str = "", expires_at: datetime | None = None) -> IssuedKey:
        try:
            role = Role(role).value
        except ValueError:
            raise Invalid(
                f"unknown role {role!r}; roles are {', '.join(r.value for r in Role)}"
            ) from None
        prefix = secrets.token_hex(4)
        secret = f"{KEY_PREFIX}{prefix}_{secrets.token_urlsafe(32)}"
        key = self.keys.add(
            ApiKey(
                prefix=prefix,
                secret_sha256=hash_secret(secret),
                role=role,
                name=name,
                expires_at=expires_at,
            )
        )
        return IssuedKey(key, secret)

    def authenticate(self, secret: str) -> ApiKey:
        """The key, its last use noted (at most once a minute: a write per request would cost
        every read a commit); 401 when unknown, revoked or expired."""
        key = self.keys.by_secret_hash(hash_secret(secret))
        if key is None or key.revoked_at is not None:
            raise Unauthorized("the API key is unknown or revoked")
        now = utcnow()
        if key.expires_at is not None and key.expires_at <= now:
            raise Unauthorized(f"the API key expired at {key.expires_at.isoformat()}")
        if key.last_used_at is None or now - key.last_used_at >= LAST_USE_RESOLUTION:
            key.last_used_at = now
            self.keys.session.commit()
        return key

    def list(self) -> Sequence[ApiKey]:
        return self.keys.list()

    def revoke(self, key_id: str) -> ApiKey:
        key = self.keys.get(key_id)
        if key is None:
            raise NotFound(f"no API key {key_id}")
        if key.revoked_at is None:
            key.revoked_at = utcnow()
        return key

    def audit_page(
        self, *, key_id: str | None, limit: int, offset: int
    ) -> tuple[Sequence[AuditEntry], int]:
        return self.keys.audit_page(key_id=key_id, limit=limit, offset=offset)
