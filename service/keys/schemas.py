from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

from service.keys.models import Role


class KeyCreate(BaseModel):
    role: Role
    name: str = Field(default="", max_length=200)


class KeyOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: str
    prefix: str
    role: Role
    name: str
    created_at: datetime
    revoked_at: datetime | None


class IssuedKeyOut(KeyOut):
    secret: str = Field(description="The key itself. Shown only in this response.")
