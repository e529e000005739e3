"""Telling waiting clients when a submission's status changes, at little cost.

A client that waits for its scores (the submission page, `capeval submit --wait`) keeps
one Server-Sent Events stream open instead of asking again every second. Each server
process runs one watcher: every `INTERVAL` seconds it reads the status of all the
submissions someone is waiting for in one query (by primary key), and wakes the streams
of those that changed; scoring may happen in any process or worker.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from datetime import datetime

import anyio
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from capeval.server.models import Status, Submission

log = logging.getLogger(__name__)

#: How often the watched statuses are read, in seconds.
INTERVAL = 0.5
FINISHED = frozenset({Status.SCORED, Status.FAILED})


@dataclass(frozen=True)
class StatusNow:
    id: int
    status: str
    reason: str | None
    updated_at: datetime

    @property
    def finished(self) -> bool:
        return Status(self.status) in FINISHED

    def as_json(self) -> dict:
        return {"id": self.id, "status": self.status, "reason": self.reason,
                "updated_at": self.updated_at.isoformat()}


#: What a status is read from: the submission's row alone, by its key.
_COLUMNS = (Submission.id, Submission.status, Submission.reason, Submission.updated_at)


def _status(row) -> StatusNow:
    return StatusNow(row.id, str(row.status), row.reason, row.updated_at)


def status_of(session: Session, submission_id: int) -> tuple[int, StatusNow] | None:
    """(team id, status) of one submission, from its row alone; None if there is none."""
    row = session.execute(select(Submission.team_id, *_COLUMNS)
                          .where(Submission.id == submission_id)).first()
    return None if row is None else (row.team_id, _status(row))


class StatusWatcher:
    """Statuses of the submissions being waited for, read together."""

    def __init__(self, sessions: sessionmaker[Session], interval: float = INTERVAL) -> None:
        self._sessions = sessions
        self._interval = interval
        self._lock = threading.Lock()
        self._waiting: dict[int, int] = {}  # submission id -> streams waiting for it
        self._latest: dict[int, StatusNow] = {}
        self._changed = anyio.Event()

    def _read(self, ids: list[int]) -> dict[int, StatusNow]:
        with self._sessions() as session:
            rows = session.execute(select(*_COLUMNS).where(Submission.id.in_(ids))).all()
        return {r.id: _status(r) for r in rows}

    async def run(self) -> None:
        """Read the watched statuses every interval, for as long as the server runs."""
        while True:
            await anyio.sleep(self._interval)
            with self._lock:
                ids = list(self._waiting)
            if not ids:
                continue
            try:
                latest = await anyio.to_thread.run_sync(self._read, ids)
            except Exception:  # a database blip: the streams wait for the next read
                log.warning("reading the watched statuses failed", exc_info=True)
                continue
            with self._lock:
                changed = any(self._latest.get(i) != s for i, s in latest.items())
                self._latest.update(latest)
            if changed:
                self._changed.set()
                self._changed = anyio.Event()

    async def changes(self, now: StatusNow):
        """`now`, then each new status of the submission until it is finished."""
        with self._lock:
            self._waiting[now.id] = self._waiting.get(now.id, 0) + 1
            self._latest.setdefault(now.id, now)
        try:
            shown = now
            yield now
            while not shown.finished:
                # No await between the look and the wait: a change cannot slip between.
                latest = self._latest.get(now.id, shown)
                if latest != shown:
                    shown = latest
                    yield latest
                    continue
                event = self._changed
                with anyio.move_on_after(15):
                    await event.wait()
                if self._latest.get(now.id, shown) == shown:
                    yield None  # nothing new: the stream sends a keep-alive
        finally:
            with self._lock:
                self._waiting[now.id] -= 1
                if not self._waiting[now.id]:
                    del self._waiting[now.id]
                    self._latest.pop(now.id, None)
