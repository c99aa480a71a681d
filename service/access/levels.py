"""Visibility levels and how they combine. Pure: no database, no web.

A row's *access* is its level (who may see it) and, for an embargo, the moment it becomes
public. Rows that inherit (a scan from its objects, a job from its scan, a file from its job)
take the most restrictive of what they inherit from and their own setting.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, date, datetime, time
from enum import StrEnum


class Visibility(StrEnum):
    public = "public"  # anyone, without a key
    restricted = "restricted"  # any valid key, whatever its role
    private = "private"  # curators and admins


LEVEL = {Visibility.public: 0, Visibility.restricted: 1, Visibility.private: 2}
LEVEL_NAMES = {level: visibility for visibility, level in LEVEL.items()}
PUBLIC, RESTRICTED, PRIVATE = 0, 1, 2
#: The store's datasets below the whole collection's (which curators query), by level.
AUDIENCES = {PUBLIC: "public", RESTRICTED: "restricted"}
#: Roles that see private rows; every other role sees restricted ones.
PRIVATE_ROLES = frozenset({"curator", "admin"})


@dataclass(frozen=True)
class Access:
    """``level`` 0 public, 1 restricted, 2 private; ``public_from``: when an embargo ends
    (then anyone may see it), None for no end."""

    level: int = PUBLIC
    public_from: datetime | None = None

    def visible_to(self, viewer_level: int, now: datetime) -> bool:
        return self.level <= viewer_level or (
            self.public_from is not None and self.public_from <= now
        )


OPEN = Access()


def embargo_end(day: date | datetime | str | None) -> datetime | None:
    """An embargo date's end as a UTC instant: public from the start of that day (an ISO
    date as a record's JSON holds it, or a date)."""
    if day is None:
        return None
    if isinstance(day, str):
        day = date.fromisoformat(day)
    if isinstance(day, datetime):
        return day if day.tzinfo else day.replace(tzinfo=UTC)
    return datetime.combine(day, time.min, tzinfo=UTC)


def own_access(
    visibility: str | None,
    embargo_until: date | datetime | str | None,
    now: datetime | None = None,
) -> Access | None:
    """What a row's own setting says (at ``now``: past its embargo, public); None when it
    has none (it inherits)."""
    if visibility is None:
        return None
    level = LEVEL[Visibility(visibility)]
    end = embargo_end(embargo_until) if level > PUBLIC else None
    if end is not None and end <= (now or datetime.now(UTC)):
        return OPEN
    return Access(level, end)


def most_restrictive(*accesses: Access | None) -> Access:
    """The access of a row that every one of ``accesses`` restricts (None: no say).

    Past every embargo it is public only when each restricting part's embargo has ended, so a
    part without an end keeps it closed (a safe over-restriction: it then stays at the
    highest level, not the one the other parts would leave)."""
    closed = [a for a in accesses if a is not None and a.level > PUBLIC]
    if not closed:
        return OPEN
    level = max(a.level for a in closed)
    ends = [a.public_from for a in closed]
    public_from = None if any(end is None for end in ends) else max(e for e in ends if e)
    return Access(level, public_from)


@dataclass(frozen=True)
class Viewer:
    """Who reads: the level they may see and their key (for what they own)."""

    level: int = PUBLIC
    key_id: str | None = None

    @classmethod
    def of_role(cls, role: str | None, key_id: str | None = None) -> Viewer:
        if role is None:
            return ANONYMOUS
        return cls(PRIVATE if role in PRIVATE_ROLES else RESTRICTED, key_id)

    @property
    def sees_everything(self) -> bool:
        return self.level >= PRIVATE


ANONYMOUS = Viewer()
