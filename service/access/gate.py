"""The one place reads are filtered by who reads.

A session of the API carries its `Viewer` in ``session.info``; every ORM ``SELECT`` through it
(``get``, lists, counts, joins, subqueries, relationship loads) gets the criteria below on
every `Gated` row it touches, so no repository or route filters by hand and none can forget
to. A session without a viewer (workers, the CLI, the sweeper) sees everything.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from sqlalchemy import ColumnElement, SmallInteger, String, event, false, or_, select
from sqlalchemy.orm import Mapped, ORMExecuteState, Session, mapped_column, with_loader_criteria

from service.access.levels import Access, Viewer
from service.db import utcnow

VIEWER = "viewer"  # session.info key


class Gated:
    """Columns of a row that not everyone may see. ``access_level`` and ``public_from`` are
    derived (`service.access.inherit`), never set by hand; ``owner_key_id`` is the key that
    asked for the row, which always sees it."""

    access_level: Mapped[int] = mapped_column(SmallInteger, default=0, server_default="0")
    public_from: Mapped[datetime | None] = mapped_column(default=None)
    owner_key_id: Mapped[str | None] = mapped_column(String(36))

    @property
    def access(self) -> Access:
        return Access(self.access_level or 0, self.public_from)


def set_viewer(session: Session, viewer: Viewer) -> None:
    session.info[VIEWER] = viewer


def viewer_of(session: Session) -> Viewer | None:
    return session.info.get(VIEWER)


def visible(columns: Any, level: int, key_id: str | None, now: datetime) -> ColumnElement[bool]:
    """The rows of a gated table (its ORM class or its ``.c``) that this viewer may see."""
    own = columns.owner_key_id == key_id if key_id is not None else false()
    return or_(columns.access_level <= level, columns.public_from <= now, own)


@event.listens_for(Session, "do_orm_execute")
def _only_what_the_viewer_may_see(state: ORMExecuteState) -> None:
    viewer = state.session.info.get(VIEWER)
    if viewer is None or viewer.sees_everything or not state.is_select or state.is_column_load:
        return
    level, key_id, now = viewer.level, viewer.key_id, utcnow()
    # One criterion over the mixin reaches every gated class wherever the statement reads it,
    # subqueries included (a count's), which a criterion per class of `state.all_mappers`
    # would miss.
    state.statement = state.statement.options(
        with_loader_criteria(
            Gated,
            lambda cls: visible(cls, level, key_id, now),
            include_aliases=True,
            track_closure_variables=True,
        )
    )


def hidden_ids(session: Session, model: type[Gated]) -> frozenset[str]:
    """Ids of ``model``'s rows the session's viewer may not see (for rankings over cached
    matrices, which hold every row); empty for a session without a viewer."""
    viewer = viewer_of(session)
    if viewer is None or viewer.sees_everything:
        return frozenset()
    table = model.__table__  # type: ignore[attr-defined]
    # A Core select: no ORM entity, so the criteria above do not hide the hidden rows from it.
    c, now = table.c, utcnow()
    # `visible` negated by hand: NOT over a NULL comparison would drop the row
    query = select(c.id).where(
        c.access_level > viewer.level,
        or_(c.public_from.is_(None), c.public_from > now),
        or_(c.owner_key_id.is_(None), c.owner_key_id != (viewer.key_id or "")),
    )
    return frozenset(session.scalars(query))


@event.listens_for(Session, "before_flush")
def _derive_access(session: Session, _context: Any, _instances: Any) -> None:
    # imported here: the derivation reads the gated models, which import this module
    from service.access.inherit import derive_pending

    derive_pending(session)
