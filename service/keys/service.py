from __future__ import annotations

import hashlib
import secrets
from collections.abc import Sequence
from typing import NamedTuple

from sqlalchemy.orm import Session

from service.db import utcnow
from service.errors import Invalid, NotFound, Unauthorized
from service.keys.models import ApiKey, Role
from service.keys.repository import KeyRepository

KEY_PREFIX = "hk_"


class IssuedKey(NamedTuple):
    key: ApiKey
    secret: str  # shown once, never stored


def hash_secret(secret: str) -> str:
    # Keys are 256 random bits, so a fast hash is enough: there is nothing to brute-force.
    return hashlib.sha256(secret.encode()).hexdigest()


class KeyService:
    def __init__(self, session: Session) -> None:
        self.keys = KeyRepository(session)

    def issue(self, role: str, name: str = "") -> IssuedKey:
        try:
            role = Role(role).value
        except ValueError:
            raise Invalid(
                f"unknown role {role!r}; roles are {', '.join(r.value for r in Role)}"
            ) from None
        prefix = secrets.token_hex(4)
        secret = f"{KEY_PREFIX}{prefix}_{secrets.token_urlsafe(32)}"
        key = self.keys.add(
            ApiKey(prefix=prefix, secret_sha256=hash_secret(secret), role=role, name=name)
        )
        return IssuedKey(key, secret)

    def authenticate(self, secret: str) -> ApiKey:
        key = self.keys.by_secret_hash(hash_secret(secret))
        if key is None or key.revoked_at is not None:
            raise Unauthorized("the API key is unknown or revoked")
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
