"""Leaderboards served from memory: computed once per change, the change seen cheaply.

Every change that can alter a leaderboard (a publication made or withdrawn, scores
written, a submission's method, description or paper edited, a reference set added or
its human baseline set, a team, split or challenge renamed) bumps one counter in the
database in the transaction that makes it: a `before_flush` hook on every session
(models.py), so no code path can forget. Each process keeps the leaderboards it has
computed with the counter they were computed at, and one task per process (`run`) reads
the counter every `CHECK_SECONDS` (one row by its primary key): every process serves a
change within that time, whichever process or worker made it, and a request for a kept
leaderboard never waits for the database. (When each request due after a check read the
counter itself, the whole crowd of readers went through the thread pool at each check:
200 readers waited 300 ms there twice a second, the p99 of the load bench.)
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
import weakref
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import anyio
from sqlalchemy import event, select
from sqlalchemy.orm import Session, sessionmaker

from capeval.server.models import LEADERBOARDS_CHANGED, LeaderboardVersion

log = logging.getLogger("capeval.server")

#: How often a process reads the counter, in seconds.
CHECK_SECONDS = 0.5
#: The oldest reading a request answers from memory with: when the reader task falls
#: this far behind (a slow database), requests read the counter themselves.
MAX_AGE_SECONDS = 1.0
#: When the counter has moved, the reader task recomputes the leaderboards asked for in
#: the last `IN_USE_SECONDS`, for at most `RECOMPUTE_SECONDS`, before it serves the new
#: counter: requests go on getting the previous leaderboard meanwhile instead of all
#: waiting for the first that computes it (the rest are computed on demand).
IN_USE_SECONDS = 60.0
RECOMPUTE_SECONDS = 0.25
#: At start-up the reader task computes the leaderboards a crowd asks for first, for at
#: most this long, so that after a restart the first wave does not queue behind them.
WARM_SECONDS = 5.0
#: Leaderboards kept per process (challenge x split x reference set x sort x order).
MAX_ENTRIES = 2048

#: The caches of this process: a change committed here is seen by them at once.
_CACHES: weakref.WeakSet[LeaderboardCache] = weakref.WeakSet()


@event.listens_for(Session, "after_commit")
def _renew_after_a_change(session: Session) -> None:
    if session.info.pop(LEADERBOARDS_CHANGED, False):
        for cache in list(_CACHES):
            cache.changed_through(session)


@event.listens_for(Session, "after_rollback")
def _forget_a_change_rolled_back(session: Session) -> None:
    session.info.pop(LEADERBOARDS_CHANGED, None)


def current_version(session: Session) -> int:
    """The counter (0 before any change)."""
    return session.scalar(select(LeaderboardVersion.value).where(LeaderboardVersion.id == 1)) or 0


T = TypeVar("T")


@dataclass
class _Entry:
    """One leaderboard of a process: how to compute it, when it was last asked for, and
    its last value with the counter it was computed at (version -1: none yet)."""

    compute: Callable[[Session], Any]
    used: float
    version: int = -1
    value: Any = None
    computing: threading.Lock = field(default_factory=threading.Lock)

    def current(self, version: int) -> tuple[int, Any] | None:
        return (self.version, self.value) if self.version == version >= 0 else None


class LeaderboardCache:
    """Values computed from the database, kept until the counter moves."""

    def __init__(self, sessions: sessionmaker[Session], check_seconds: float = CHECK_SECONDS,
                 clock: Callable[[], float] = time.monotonic,
                 max_age_seconds: float = MAX_AGE_SECONDS) -> None:
        self._sessions = sessions
        self._check_seconds = check_seconds
        self._max_age = max(max_age_seconds, check_seconds)
        self._clock = clock
        self._lock = threading.Lock()
        self._reading = threading.Lock()
        self._version = -1
        self._checked = float("-inf")
        self._expiries = 0  # changes committed in this process so far
        self._entries: dict[Hashable, _Entry] = {}
        # key -> the computation async requests for it wait on together (per event loop)
        self._pending: dict[Hashable, tuple[asyncio.AbstractEventLoop, asyncio.Future]] = {}
        _CACHES.add(self)

    def changed_through(self, session: Session) -> None:
        """A change was committed through `session` in this process. On this cache's
        database, the leaderboards in use are recomputed now, in the committing thread:
        the change's own request waits for them (so its client sees the change at once),
        the crowd gets the previous leaderboards meanwhile and the new ones after, none
        of them waiting. Elsewhere, or if that fails: read at the next request."""
        if session.get_bind() is self._sessions.kw.get("bind"):
            try:
                self.refresh(recompute_in_use=True)
                return
            except Exception:
                log.warning("recomputing the leaderboards after a change failed",
                            exc_info=True)
        self.expire()

    def expire(self) -> None:
        """Read the counter again at the next request (a change was committed here)."""
        with self._lock:
            self._checked = float("-inf")
            self._expiries += 1

    def refresh(self, unless_newer_than: float | None = None, *,
                recompute_in_use: bool = False) -> int:
        """Read the counter now, or (`unless_newer_than` seconds) only if the last
        reading is older: one thread at a time, so a crowd whose check fell due together
        waits for one read. `recompute_in_use`: when the counter has moved, first
        recompute the leaderboards in use (for at most RECOMPUTE_SECONDS)."""
        with self._reading:
            with self._lock:
                if (unless_newer_than is not None
                        and self._clock() - self._checked < unless_newer_than):
                    return self._version  # read while this thread waited
                expiries, started, known = self._expiries, self._clock(), self._version
            recomputed: dict[Hashable, Any] = {}
            with self._sessions() as session:
                version = current_version(session)
                if recompute_in_use and version != known:
                    recomputed = self._recompute_in_use(session, started)
            with self._lock:
                for key, value in recomputed.items():
                    if (entry := self._entries.get(key)) is not None:
                        entry.version, entry.value = version, value
                # A change committed here while the row was read may be newer than it:
                # then the reading is not kept, and the next request reads again.
                if self._expiries == expiries and started >= self._checked:
                    self._version, self._checked = version, started
            return version

    def _recompute_in_use(self, session: Session, started: float) -> dict[Hashable, Any]:
        """The leaderboards asked for in the last IN_USE_SECONDS, most recent first,
        computed again; one that fails is forgotten (e.g. a split renamed away), so it
        is not retried at every change: its next request computes it and gets the error."""
        with self._lock:
            in_use = sorted(((k, e) for k, e in self._entries.items()
                             if started - e.used < IN_USE_SECONDS and e.version >= 0),
                            key=lambda item: item[1].used, reverse=True)
        recomputed = {}
        for key, entry in in_use:
            if self._clock() - started > RECOMPUTE_SECONDS:
                break
            try:
                recomputed[key] = entry.compute(session)
            except Exception:
                log.debug("recomputing leaderboard %r failed", key, exc_info=True)
                self._forget(key, entry)
        return recomputed

    def _forget(self, key: Hashable, entry: _Entry) -> None:
        with self._lock:
            if self._entries.get(key) is entry:
                del self._entries[key]

    async def run(self, warm: Callable[[Session], Iterable[tuple[Hashable, Callable[
            [Session], Any]]]] | None = None) -> None:
        """Read the counter every `check_seconds` for as long as the server runs, so
        that requests find it fresh (`peek`) and never wait for the database; first
        compute the (key, compute) pairs that `warm(session)` lists."""
        if warm is not None:
            try:
                await anyio.to_thread.run_sync(self._warm, warm)
            except Exception:  # the requests will compute them, and say what is wrong
                log.warning("computing the leaderboards at start-up failed", exc_info=True)
        while True:
            try:
                await anyio.to_thread.run_sync(
                    lambda: self.refresh(recompute_in_use=True))
            except Exception:  # a database blip: requests read it themselves meanwhile
                log.warning("reading the leaderboard counter failed", exc_info=True)
            await anyio.sleep(self._check_seconds)

    def _warm(self, warm: Callable[[Session], Iterable[tuple[Hashable, Callable]]]) -> None:
        started = self._clock()
        with self._sessions() as session:
            wanted = list(warm(session))
        for key, compute in wanted:
            if self._clock() - started > WARM_SECONDS:
                break
            try:
                self.get(key, compute)
            except Exception:  # e.g. a split without references yet: shown on request
                log.debug("computing leaderboard %r failed", key, exc_info=True)

    def version(self) -> int:
        """The counter as of at most `check_seconds` ago, read now if it is older."""
        with self._lock:
            if self._clock() - self._checked < self._check_seconds:
                return self._version
        return self.refresh(unless_newer_than=self._check_seconds)

    def peek(self, key: Hashable) -> tuple[int, Any] | None:
        """(version, value) of `key` when it is kept, the counter was read less than
        `max_age_seconds` ago (`run` reads it every `check_seconds`) and has not moved;
        None otherwise. Never touches the database, so an async route can answer from
        it in the event loop."""
        with self._lock:
            now = self._clock()
            if now - self._checked >= self._max_age:
                return None
            entry = self._entries.get(key)
            hit = entry.current(self._version) if entry is not None else None
            if hit is not None:
                entry.used = now
            return hit

    async def aget(self, key: Hashable, compute: Callable[[Session], T]) -> tuple[int, T]:
        """`get` for an async route: answered in the event loop while the kept value is
        current (`peek`); otherwise one worker thread reads or computes it, and every
        request for the same key that comes meanwhile waits for that one (not each in a
        thread of its own: a crowd arriving at a cold key would fill the pool)."""
        hit = self.peek(key)
        if hit is not None:
            return hit
        loop = asyncio.get_running_loop()
        pending = self._pending.get(key)
        if pending is None or pending[0] is not loop:
            future = asyncio.ensure_future(anyio.to_thread.run_sync(self.get, key, compute))
            future.add_done_callback(lambda done: self._forget_pending(key, done))
            self._pending[key] = pending = (loop, future)
        return await asyncio.shield(pending[1])

    def _forget_pending(self, key: Hashable, done: asyncio.Future) -> None:
        if self._pending.get(key, (None, None))[1] is done:
            del self._pending[key]
        if not done.cancelled():
            done.exception()  # retrieved: the waiters got it, or all of them went away

    def get(self, key: Hashable, compute: Callable[[Session], T]) -> tuple[int, T]:
        """(version, value) of `key`: the kept value while the counter has not moved,
        else `compute(session)` (once per key at a time: concurrent requests for a stale
        key wait for one computation). Exceptions from `compute` are not kept, nor is the
        key: a leaderboard that cannot be computed is not recomputed at each change."""
        version = self.version()
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                if len(self._entries) >= MAX_ENTRIES:
                    self._entries.clear()
                entry = self._entries[key] = _Entry(compute, self._clock())
            else:
                entry.compute, entry.used = compute, self._clock()
            hit = entry.current(version)
        if hit is not None:
            return hit
        with entry.computing:
            with self._lock:
                hit = entry.current(version)
            if hit is not None:
                return hit
            # The counter was read before the data: a change in between is newer than
            # `version`, so the value is recomputed at the next check, never kept stale.
            try:
                with self._sessions() as session:
                    value = compute(session)
            except Exception:
                if entry.version < 0:
                    self._forget(key, entry)
                raise
            with self._lock:
                if entry.version <= version:
                    entry.version, entry.value = version, value
            return version, value
