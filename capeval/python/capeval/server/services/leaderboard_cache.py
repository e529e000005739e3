"""Leaderboards served from memory: computed once per change, the change seen cheaply.

Every change that can alter a leaderboard (a publication made or withdrawn, scores
written, a submission's method, description or paper edited, a reference set added or
its human baseline set, a team, split or challenge renamed) bumps one counter in the
database in the transaction that makes it: a `before_flush` hook on every session
(models.py), so no code path can forget. Each process keeps the leaderboards it has
computed with the counter they were computed at, and reads the counter at most every
`CHECK_SECONDS` (one row by its primary key): every process serves a change within that
time, whichever process or worker made it, with no database round trip on the requests
in between.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import anyio
from sqlalchemy import event, select
from sqlalchemy.orm import Session, sessionmaker

from capeval.server.models import LEADERBOARDS_CHANGED, LeaderboardVersion

#: How stale a process's view of the counter may be, in seconds.
CHECK_SECONDS = 0.5
#: Leaderboards kept per process (challenge x split x reference set x sort x order).
MAX_ENTRIES = 2048

#: The caches of this process: a change committed here is seen by them at once.
_CACHES: weakref.WeakSet[LeaderboardCache] = weakref.WeakSet()


@event.listens_for(Session, "after_commit")
def _expire_after_a_change(session: Session) -> None:
    if session.info.pop(LEADERBOARDS_CHANGED, False):
        for cache in list(_CACHES):
            cache.expire()


@event.listens_for(Session, "after_rollback")
def _forget_a_change_rolled_back(session: Session) -> None:
    session.info.pop(LEADERBOARDS_CHANGED, None)


def current_version(session: Session) -> int:
    """The counter (0 before any change)."""
    return session.scalar(select(LeaderboardVersion.value).where(LeaderboardVersion.id == 1)) or 0


T = TypeVar("T")


class LeaderboardCache:
    """Values computed from the database, kept until the counter moves."""

    def __init__(self, sessions: sessionmaker[Session], check_seconds: float = CHECK_SECONDS,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._sessions = sessions
        self._check_seconds = check_seconds
        self._clock = clock
        self._lock = threading.Lock()
        self._reading = threading.Lock()
        self._version = -1
        self._checked = float("-inf")
        self._values: dict[Hashable, tuple[int, Any]] = {}
        self._computing: dict[Hashable, threading.Lock] = {}
        _CACHES.add(self)

    def expire(self) -> None:
        """Read the counter again at the next request (a change was committed here)."""
        with self._lock:
            self._checked = float("-inf")

    def version(self) -> int:
        """The counter as of at most `check_seconds` ago: read by one thread at a time
        (the others, the crowd whose check fell due together, wait for its answer)."""
        with self._lock:
            if self._clock() - self._checked < self._check_seconds:
                return self._version
        with self._reading:
            with self._lock:
                if self._clock() - self._checked < self._check_seconds:
                    return self._version  # read while this thread waited
            now = self._clock()
            with self._sessions() as session:
                version = current_version(session)
            with self._lock:
                self._version, self._checked = version, now
            return version

    def peek(self, key: Hashable) -> tuple[int, Any] | None:
        """(version, value) of `key` when it is kept and the counter was read less than
        `check_seconds` ago and has not moved; None otherwise. Never touches the
        database, so an async route can answer from it in the event loop."""
        with self._lock:
            if self._clock() - self._checked >= self._check_seconds:
                return None
            hit = self._values.get(key)
            return hit if hit is not None and hit[0] == self._version else None

    async def aget(self, key: Hashable, compute: Callable[[Session], T]) -> tuple[int, T]:
        """`get` for an async route: answered in the event loop while the kept value is
        current (`peek`), the database work only in a worker thread."""
        return self.peek(key) or await anyio.to_thread.run_sync(self.get, key, compute)

    def get(self, key: Hashable, compute: Callable[[Session], T]) -> tuple[int, T]:
        """(version, value) of `key`: the kept value while the counter has not moved,
        else `compute(session)` (once per key at a time: concurrent requests for a stale
        key wait for one computation). Exceptions from `compute` are not kept."""
        version = self.version()
        hit = self._values.get(key)
        if hit is not None and hit[0] == version:
            return hit
        with self._lock:
            lock = self._computing.setdefault(key, threading.Lock())
        with lock:
            hit = self._values.get(key)
            if hit is not None and hit[0] == version:
                return hit
            # The counter was read before the data: a change in between is newer than
            # `version`, so the value is recomputed at the next check, never kept stale.
            with self._sessions() as session:
                value = compute(session)
            with self._lock:
                if len(self._values) >= MAX_ENTRIES:
                    self._values.clear()
                self._values[key] = (version, value)
            return version, value
