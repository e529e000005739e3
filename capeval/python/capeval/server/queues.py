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

import logging
import queue
import threading
from typing import Protocol

from sqlalchemy import inspect, make_url, select
from sqlalchemy.orm import Session, sessionmaker

from capeval.server.core.db import make_engine, session_factory
from capeval.server.models import Status, Submission
from capeval.server.services.scoring import score_submission

log = logging.getLogger(__name__)

QUEUE_NAME = "scoring"


class ScoringQueue(Protocol):
    def enqueue(self, submission_id: int) -> None: ...


def unfinished(sessions: sessionmaker[Session]) -> list[int]:
    """Submissions whose scoring job may have been lost (queued, or left scoring)."""
    with sessions() as session:
        return list(session.scalars(select(Submission.id).where(
            Submission.status.in_([Status.QUEUED, Status.SCORING])).order_by(Submission.id)))


class InProcessQueue:
    """Scores submissions one at a time on a daemon thread of this process."""

    def __init__(self, sessions: sessionmaker[Session]) -> None:
        self._sessions = sessions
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
        while (submission_id := self._jobs.get()) is not None:
            try:
                status = score_submission(self._sessions, submission_id)
                log.info("submission %s: %s", submission_id, status)
            except Exception:  # the job stays recoverable; the worker goes on
                log.exception("scoring submission %s failed", submission_id)
            finally:
                self._jobs.task_done()
        self._jobs.task_done()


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

    def __init__(self, database_url: str) -> None:
        import procrastinate

        self.database_url = database_url
        self.app = procrastinate.App(
            connector=procrastinate.PsycopgConnector(conninfo=_conninfo(database_url)))
        self._sessions: sessionmaker[Session] | None = None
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
        with self.app.open():
            self.task.defer(submission_id=submission_id)

    def run_worker(self, *, wait: bool = True, concurrency: int = 1) -> None:
        """Run jobs until stopped (SIGINT/SIGTERM), or, with wait=False, until the queue
        is empty."""
        with self.app.open():
            self.app.run_worker(queues=[QUEUE_NAME], wait=wait, concurrency=concurrency)

    def _score(self, submission_id: int) -> str:
        if self._sessions is None:
            self._sessions = session_factory(make_engine(self.database_url))
        return str(score_submission(self._sessions, submission_id))
