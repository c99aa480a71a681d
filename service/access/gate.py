"""The one place reads are filtered by who reads.

A session of the API carries its `Viewer` in ``session.info``; every ORM ``SELECT`` through it
(``get``, lists, counts, joins, subqueries, relationship loads) gets the criteria below on
every `Gated` row it touches, so no repository or route filters by hand and none can forget
to. A session without a viewer (workers, the CLI, the sweeper) sees everything.
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import datetime
from typing import Any

from sqlalchemy import (
    ColumnElement,
    Index,
    Select,
    SmallInteger,
    String,
    and_,
    event,
    func,
    literal_column,
    or_,
    select,
    text,
)
from sqlalchemy.orm import (
    Mapped,
    ORMExecuteState,
    Session,
    declared_attr,
    mapped_column,
    with_loader_criteria,
)

from service.access.levels import Access, Viewer
from service.db import utcnow

VIEWER = "viewer"  # session.info key
#: an execution option: run this statement without the viewer's criteria (`count_visible`)
UNFILTERED = "heritage_unfiltered"
HIDDEN_INDEX_COLUMNS = ("access_level", "public_from", "owner_key_id")
NO_KEY = "-"  # an owner no key id equals (ids are UUIDs): the anonymous caller owns nothing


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

    @declared_attr.directive
    def __table_args__(cls) -> tuple[Index, ...]:
        # the few rows not everyone may see, with all `hidden` reads: `count_visible` counts
        # them from the index alone
        hidden_rows = text("access_level > 0")
        return (
            Index(
                f"ix_{cls.__tablename__}_hidden",  # type: ignore[attr-defined]
                *HIDDEN_INDEX_COLUMNS,
                sqlite_where=hidden_rows,
                postgresql_where=hidden_rows,
            ),
        )


def set_viewer(session: Session, viewer: Viewer) -> None:
    session.info[VIEWER] = viewer


def viewer_of(session: Session) -> Viewer | None:
    return session.info.get(VIEWER)


def visible(columns: Any, level: int, key_id: str | None, now: datetime) -> ColumnElement[bool]:
    """The rows of a gated table (its ORM class or its ``.c``) that this viewer may see."""
    # one shape whoever asks (no Python branch on the key): the criteria below are a cached
    # lambda, whose SQL is built once and reused with the next caller's values
    own = columns.owner_key_id == owner_of(key_id)
    return or_(columns.access_level <= level, columns.public_from <= now, own)


def owner_of(key_id: str | None) -> str:
    """The owner a caller's rows carry: its key id; the anonymous caller owns nothing."""
    return key_id or NO_KEY


def hidden(columns: Any, level: int, key_id: str | None, now: datetime) -> ColumnElement[bool]:
    """`visible` negated by hand (NOT over a NULL comparison would drop the row)."""
    return and_(
        # the partial index's own term, as a literal: a planner uses the index only when the
        # query's WHERE visibly implies the index's (a bound parameter does not)
        columns.access_level > literal_column("0"),
        columns.access_level > level,
        or_(columns.public_from.is_(None), columns.public_from > now),
        or_(columns.owner_key_id.is_(None), columns.owner_key_id != (key_id or "")),
    )


@event.listens_for(Session, "do_orm_execute")
def _only_what_the_viewer_may_see(state: ORMExecuteState) -> None:
    viewer = state.session.info.get(VIEWER)
    if viewer is None or viewer.sees_everything or not state.is_select or state.is_column_load:
        return
    if state.execution_options.get(UNFILTERED):
        return
    level, owner, now = viewer.level, owner_of(viewer.key_id), utcnow()
    # One criterion over the mixin reaches every gated class wherever the statement reads it,
    # subqueries included (a count's), which a criterion per class of `state.all_mappers`
    # would miss.
    state.statement = state.statement.options(
        with_loader_criteria(
            Gated,
            lambda cls: visible(cls, level, owner, now),
            include_aliases=True,
            track_closure_variables=True,
        )
    )


def hidden_ids(
    session: Session, model: type[Gated], among: Iterable[str] | None = None
) -> frozenset[str]:
    """Ids of ``model``'s rows the session's viewer may not see (all of them, or those
    ``among`` these): for rankings over cached matrices, which hold every row, and for what a
    page's records name. Empty for a session without a viewer."""
    viewer = viewer_of(session)
    wanted = None if among is None else list(among)
    if viewer is None or viewer.sees_everything or wanted == []:
        return frozenset()
    table = model.__table__  # type: ignore[attr-defined]
    # A Core select: no ORM entity, so the criteria above do not hide the hidden rows from it.
    query = select(table.c.id).where(hidden(table.c, viewer.level, viewer.key_id, utcnow()))
    if wanted is not None:
        query = query.where(table.c.id.in_(wanted))
    return frozenset(session.scalars(query))


def count_visible(session: Session, query: Select[Any]) -> int:
    """How many rows of ``query`` the session's viewer may see.

    Counted as all of them less the hidden ones when the query reads one gated table alone:
    a database counts a whole table (or its filtered index) far faster than it tests each
    row against the viewer, and the hidden rows are few and indexed (`Gated`). Else, the
    rows the criteria keep."""
    total = select(func.count()).select_from(query.subquery())
    viewer = viewer_of(session)
    froms = query.get_final_froms()
    entity = query.column_descriptions[0].get("entity") if query.column_descriptions else None
    single = (
        isinstance(entity, type)
        and issubclass(entity, Gated)
        and len(query.column_descriptions) == 1
        and len(froms) == 1
        and froms[0] is entity.__table__  # type: ignore[attr-defined]
    )
    if viewer is None or viewer.sees_everything or not single:
        return session.scalar(total) or 0
    gone = query.where(hidden(entity, viewer.level, viewer.key_id, utcnow()))
    hidden_count = select(func.count()).select_from(gone.subquery())
    both = select(total.scalar_subquery() - hidden_count.scalar_subquery())  # one round trip
    return session.scalar(both.execution_options(**{UNFILTERED: True})) or 0


@event.listens_for(Session, "before_flush")
def _derive_access(session: Session, _context: Any, _instances: Any) -> None:
    # imported here: the derivation reads the gated models, which import this module
    from service.access.inherit import derive_pending

    derive_pending(session)
