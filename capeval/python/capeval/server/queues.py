"""Where scoring jobs wait for a worker: two real back-ends behind one small interface.

- `InProcessQueue`: a worker thread inside the server process. The embedded default
  (a SQLite file): nothing else to start.
- `ProcrastinateQueue`: procrastinate (a maintained PostgreSQL task queue) in the same
  PostgreSQL database; any number of `run_worker` processes on any number of machines
  share its queue.

Both run `services.scoring.score_submission`, which is idempotent, so a job delivered
twice (a retry after a crash, a recovery sweep) still scores a submission once.
"""

from __future__ import annotations

import asyncio
import logging
import queue
import threading
from typing import Protocol

from sqlalchemy import inspect, make_url, select
from sqlalchemy.orm import Session, sessionmaker

from capeval.server.core.db import make_engine, session_factory
from capeval.server.models import Status, Submission
from capeval.server.services.scoring import DEFAULT_LIMITS, ScoringLimits, score_submission

log = logging.getLogger(__name__)

QUEUE_NAME = "scoring"


class ScoringQueue(Protocol):
    def enqueue(self, submission_id: int) -> None:
        """Ask for the submission to be scored (after its row is committed)."""

    def recover(self) -> int:
        """Enqueue the submissions a previous run left unscored; returns how many."""

    def join(self) -> None:
        """Wait for the jobs this process runs itself (none for separate workers)."""

    def close(self) -> None: ...


def unfinished(sessions: sessionmaker[Session]) -> list[int]:
    """Submissions whose scoring job may have been lost (queued, or left scoring)."""
    with sessions() as session:
        return list(session.scalars(select(Submission.id).where(
            Submission.status.in_([Status.QUEUED, Status.SCORING])).order_by(Submission.id)))


class InProcessQueue:
    """Scores submissions one at a time on a daemon thread of this process.

    When idle it looks for queued submissions every `poll_seconds` (a job whose enqueue
    was lost, or submissions queued for rescoring by `capeval admin rescore` from another
    process), so nothing queued waits forever."""

    def __init__(self, sessions: sessionmaker[Session], poll_seconds: float = 5.0,
                 limits: ScoringLimits = DEFAULT_LIMITS) -> None:
        self._sessions = sessions
        self._poll_seconds = poll_seconds
        self._limits = limits
        self._jobs: queue.Queue[int | None] = queue.Queue()
        self._thread = threading.Thread(target=self._work, name="capeval-scoring", daemon=True)
        self._thread.start()

    def enqueue(self, submission_id: int) -> None:
        self._jobs.put(submission_id)

    def recover(self) -> int:
        """Re-enqueue what a previous run of the server left unscored; returns how many."""
        ids = unfinished(self._sessions)
        for submission_id in ids:
            self.enqueue(submission_id)
        return len(ids)

    def join(self) -> None:
        """Wait until every enqueued job has run."""
        self._jobs.join()

    def close(self) -> None:
        self._jobs.put(None)
        self._thread.join()

    def _work(self) -> None:
        while True:
            try:
                submission_id = self._jobs.get(timeout=self._poll_seconds)
            except queue.Empty:
                self._sweep()
                continue
            if submission_id is None:
                self._jobs.task_done()
                return
            try:
                status = score_submission(self._sessions, submission_id, self._limits)
                log.info("submission %s: %s", submission_id, status,
                         extra={"submission_id": submission_id, "status": str(status)})
            except Exception:  # the job stays recoverable; the worker goes on
                log.exception("scoring submission %s failed", submission_id)
            finally:
                self._jobs.task_done()

    def _sweep(self) -> None:
        try:
            with self._sessions() as session:
                ids = session.scalars(select(Submission.id).where(
                    Submission.status == Status.QUEUED).order_by(Submission.id)).all()
        except Exception:  # the database is away for a moment: try again next time
            log.exception("looking for queued submissions failed")
            return
        for submission_id in ids:
            self.enqueue(submission_id)


def _conninfo(database_url: str) -> str:
    """libpq's form of a SQLAlchemy PostgreSQL URL (postgresql+psycopg://... -> postgresql://...)."""
    url = make_url(database_url)
    if url.get_backend_name() != "postgresql":
        raise ValueError(f"procrastinate needs PostgreSQL, not {url.get_backend_name()}: "
                         f"use the in-process queue for SQLite")
    return url.set(drivername="postgresql").render_as_string(hide_password=False)


class ProcrastinateQueue:
    """Scoring jobs in procrastinate's tables of the server's PostgreSQL database.

    A job that raises is retried (up to 5 attempts, 2 s apart); `score_submission`
    itself turns bad input into a failed submission, so only infrastructure errors
    (a lost connection) are retried."""

    def __init__(self, database_url: str, limits: ScoringLimits = DEFAULT_LIMITS) -> None:
        import procrastinate

        self.database_url = database_url
        self.limits = limits
        self.app = procrastinate.App(
            connector=procrastinate.PsycopgConnector(conninfo=_conninfo(database_url)))
        self._sessions: sessionmaker[Session] | None = None
        self._lock = threading.Lock()
        self._opened = False
        self.task = self.app.task(name="capeval.score_submission", queue=QUEUE_NAME,
                                  retry=procrastinate.RetryStrategy(max_attempts=5, wait=2),
                                  pass_context=False)(self._score)

    def ensure_schema(self) -> None:
        """Create procrastinate's tables once (they live beside the server's own)."""
        engine = make_engine(self.database_url)
        try:
            present = inspect(engine).has_table("procrastinate_jobs")
        finally:
            engine.dispose()
        if not present:
            with self.app.open():
                self.app.schema_manager.apply_schema()

    def enqueue(self, submission_id: int) -> None:
        self._open()
        self.task.defer(submission_id=submission_id)

    def _open(self) -> None:
        """Open the connection pool once, at the first job (thread-safe; the server's
        request threads share it)."""
        with self._lock:
            if not self._opened:
                self.app.open()
                self._opened = True

    def recover(self) -> int:
        """Defer a job for every unfinished submission (one whose job may have been lost
        between the commit and the defer); duplicates are harmless. Returns how many."""
        ids = unfinished(self._sessionmaker())
        for submission_id in ids:
            self.enqueue(submission_id)
        return len(ids)

    def join(self) -> None:
        """Nothing to wait for here: separate worker processes run the jobs."""

    def close(self) -> None:
        with self._lock:
            if self._opened:
                self.app.close()
                self._opened = False
        if self._sessions is not None:
            self._sessions.kw["bind"].dispose()

    def run_worker(self, *, wait: bool = True, concurrency: int = 1,
                   stalled_after: float = 30.0) -> None:
        """Run jobs until stopped (SIGINT/SIGTERM), or, with wait=False, until the queue
        is empty. Jobs of a worker that stopped sending heartbeats for `stalled_after`
        seconds (killed, its machine lost) are handed to the live workers."""
        asyncio.run(self._run_worker(wait, concurrency, stalled_after))

    async def _run_worker(self, wait: bool, concurrency: int, stalled_after: float) -> None:
        async with self.app.open_async():
            sweeper = asyncio.create_task(self._retry_stalled_forever(stalled_after))
            try:
                await self.app.run_worker_async(
                    queues=[QUEUE_NAME], wait=wait, concurrency=concurrency,
                    update_heartbeat_interval=max(stalled_after / 3, 0.5),
                    stalled_worker_timeout=stalled_after)
            finally:
                sweeper.cancel()  # and wait for it: its query must not outlive the pool
                await asyncio.gather(sweeper, return_exceptions=True)

    async def _retry_stalled_forever(self, stalled_after: float) -> None:
        while True:
            await self.retry_stalled(stalled_after)
            await asyncio.sleep(max(stalled_after / 2, 0.5))

    async def retry_stalled(self, stalled_after: float = 30.0) -> int:
        """Put back in the queue the jobs of workers silent for `stalled_after` seconds."""
        stalled = await self.app.job_manager.get_stalled_jobs(
            queue=QUEUE_NAME, seconds_since_heartbeat=stalled_after)
        for job in stalled:
            log.warning("retrying job %s of a stalled worker", job.id)
            await self.app.job_manager.retry_job(job)
        return len(stalled)

    def _sessionmaker(self) -> sessionmaker[Session]:
        if self._sessions is None:
            self._sessions = session_factory(make_engine(self.database_url))
        return self._sessions

    def _score(self, submission_id: int) -> str:
        return str(score_submission(self._sessionmaker(), submission_id, self.limits))
