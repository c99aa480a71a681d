"""The graph outbox's rows. Adding one also registers its push for after the commit, so no
caller threads outbox ids to the place that commits."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from datetime import datetime
from typing import Protocol

from sqlalchemy import delete, event, func, select, update
from sqlalchemy.orm import Session

from service.db import after_commit
from service.graphs.models import GraphOutbox

log = logging.getLogger(__name__)

#: ``session.info`` keys: who pushes the session's graphs after its commit, and whether the
#: store took every one of them (read by routes that report ``rdf_synced``).
PUSHER, PUSHED, _ENTRIES = "graph_pusher", "graphs_pushed", "graph_entries"


class GraphPusher(Protocol):
    def push(self, entry_ids: Iterable[int]) -> bool: ...


def push_after_commit(session: Session, pusher: GraphPusher) -> None:
    """Let outbox entries written in ``session`` be pushed by ``pusher`` once committed."""
    session.info[PUSHER] = pusher


@event.listens_for(Session, "after_rollback")
def _forget_entries(session: Session) -> None:
    session.info.pop(_ENTRIES, None)  # rolled back: nothing to push


def graphs_pushed(session: Session) -> bool | None:
    """After a commit: True when the store took every graph the transaction changed, False
    when some wait in the outbox, None when nothing was pushed."""
    return session.info.get(PUSHED)


class OutboxRepository:
    def __init__(self, session: Session) -> None:
        self.session = session

    def add(self, subject_kind: str, subject_id: str) -> GraphOutbox:
        """A change of the subject's graph, pushed after the commit if the session has a
        pusher (else replayed by the sweeper)."""
        entry = GraphOutbox(subject_kind=subject_kind, subject_id=subject_id)
        self.session.add(entry)
        self.session.flush()
        pusher = self.session.info.get(PUSHER)
        if pusher is not None:
            self._push_later(pusher, entry.id)
        return entry

    def _push_later(self, pusher: GraphPusher, entry_id: int) -> None:
        pending: list[int] | None = self.session.info.get(_ENTRIES)
        if pending is None:  # the first entry of this transaction: one push for them all
            pending = self.session.info[_ENTRIES] = []
            session = self.session
            session.info.pop(PUSHED, None)

            def push() -> None:
                ids = session.info.pop(_ENTRIES, [])
                try:
                    session.info[PUSHED] = pusher.push(ids)
                except Exception:  # committed already: the outbox keeps it for the sweeper
                    log.exception("pushing graphs %s after the commit failed", ids)
                    session.info[PUSHED] = False

            after_commit(session, push)
        pending.append(entry_id)

    def pending(
        self,
        limit: int = 500,
        *,
        created_before: datetime | None = None,
        due_at: datetime | None = None,
    ) -> Sequence[GraphOutbox]:
        """Live entries, oldest first: not dead, and (with ``due_at``) past their backoff."""
        query = select(GraphOutbox).where(GraphOutbox.dead_at.is_(None))
        if created_before is not None:
            query = query.where(GraphOutbox.created_at < created_before)
        if due_at is not None:
            query = query.where(
                (GraphOutbox.next_attempt_at.is_(None)) | (GraphOutbox.next_attempt_at <= due_at)
            )
        return self.session.scalars(query.order_by(GraphOutbox.id).limit(limit)).all()

    def dead(self, limit: int = 500) -> Sequence[GraphOutbox]:
        query = select(GraphOutbox).where(GraphOutbox.dead_at.is_not(None))
        return self.session.scalars(query.order_by(GraphOutbox.id).limit(limit)).all()

    def revive(self) -> int:
        """Make every dead entry live again, due at once; returns how many."""
        result = self.session.execute(
            update(GraphOutbox)
            .where(GraphOutbox.dead_at.is_not(None))
            .values(dead_at=None, next_attempt_at=None, attempts=0)
        )
        return int(result.rowcount)  # type: ignore[attr-defined]

    def get_many(self, ids: Iterable[int]) -> Sequence[GraphOutbox]:
        return self.session.scalars(select(GraphOutbox).where(GraphOutbox.id.in_(list(ids)))).all()

    def done(self, subject_kind: str, subject_id: str, up_to_id: int) -> None:
        """Drop entries for the subject written before (or at) the one just replayed."""
        self.session.execute(
            delete(GraphOutbox).where(
                GraphOutbox.subject_kind == subject_kind,
                GraphOutbox.subject_id == subject_id,
                GraphOutbox.id <= up_to_id,
            )
        )

    def count(self) -> int:
        """Live (not dead) entries."""
        query = select(func.count()).select_from(GraphOutbox).where(GraphOutbox.dead_at.is_(None))
        return self.session.scalar(query) or 0

    def oldest_pending(self) -> datetime | None:
        """When the oldest live entry was written; None when none waits."""
        query = select(func.min(GraphOutbox.created_at)).where(GraphOutbox.dead_at.is_(None))
        return self.session.scalar(query)

    def counts(self) -> dict[str, int]:
        """``{"pending": live entries, "dead": dead letters}``."""
        dead = GraphOutbox.dead_at.is_not(None)
        rows = self.session.execute(select(dead, func.count()).group_by(dead)).all()
        found = {bool(is_dead): int(n) for is_dead, n in rows}
        return {"pending": found.get(False, 0), "dead": found.get(True, 0)}
