"""Faults: a worker killed mid-job, a server restarted with jobs queued. Every
submission ends scored exactly once and the database stays consistent."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest
from server_data import bearer, free_port, queued_submission
from sqlalchemy import func, select

from capeval.server.models import Score, Status, Submission
from capeval.server.queues import ProcrastinateQueue
from capeval.server.services import admin


def _big_submission(sessions, coco_data_dir) -> int:
    """A queued submission of all 40,504 val2014 images: scoring takes long enough
    (about a second) to kill its worker in the middle."""
    results = json.loads((coco_data_dir / "results_val2014_heldout_human.json").read_text())
    return queued_submission(sessions, results=results, reference_sets=(
        ("c4", _refs(coco_data_dir / "captions_val2014_refs4.json")),))


def _refs(path):
    from capeval import io

    return io.load_references(path)


def _wait_for(sessions, submission_id, statuses, timeout=120.0) -> Submission:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with sessions() as session:
            sub = session.get(Submission, submission_id)
            if sub.status in statuses:
                return sub
        time.sleep(0.01)
    raise TimeoutError(f"submission {submission_id} never reached {statuses}")


def _consistent(sessions, ids) -> None:
    """Each submission scored once: one attempt beyond those killed, one score per
    reference set, nothing unfinished."""
    with sessions() as session:
        for submission_id in ids:
            sub = session.get(Submission, submission_id)
            assert sub.status is Status.SCORED, (sub.id, sub.status, sub.reason)
            n_sets = len(sub.split.reference_sets)
            n_scores = session.scalar(select(func.count(Score.id))
                                      .where(Score.submission_id == submission_id))
            assert n_scores == n_sets


def _worker(database_url, *extra):
    return subprocess.Popen(
        [sys.executable, "-m", "capeval.worker", "--database-url", database_url,
         *extra], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1", "CAPEVAL_LOG_FORMAT": "text"})


@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_a_worker_killed_mid_job_hands_the_job_to_another(database_url, sessions,
                                                          coco_data_dir):
    jobs = ProcrastinateQueue(database_url)
    jobs.ensure_schema()
    big = _big_submission(sessions, coco_data_dir)
    small = [queued_submission(sessions) for _ in range(3)]
    jobs.enqueue(big)
    for submission_id in small:
        jobs.enqueue(submission_id)
    jobs.close()
    doomed = _worker(database_url, "--stalled-after", "2")
    try:
        _wait_for(sessions, big, {Status.SCORING})
        doomed.send_signal(signal.SIGKILL)  # no clean-up, no heartbeat any more
        doomed.wait(timeout=10)
        with sessions() as session:
            assert session.get(Submission, big).status is Status.SCORING
    finally:
        doomed.kill()
    survivor = _worker(database_url, "--stalled-after", "2")
    try:
        _wait_for(sessions, big, {Status.SCORED, Status.FAILED}, timeout=180)
        for submission_id in small:
            _wait_for(sessions, submission_id, {Status.SCORED, Status.FAILED}, timeout=60)
    finally:
        survivor.send_signal(signal.SIGTERM)
        out, _ = survivor.communicate(timeout=30)
    _consistent(sessions, [big, *small])
    with sessions() as session:
        assert session.get(Submission, big).attempts == 2  # the killed one and the retry
    assert "stalled" in out  # the survivor says what it did


@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_server_killed_mid_job_and_restarted_scores_everything_once(
        database_url, sessions, coco_data_dir, tmp_path):
    """The embedded default: `capeval serve` on SQLite, killed while scoring, started
    again with that job and others queued."""
    big = _big_submission(sessions, coco_data_dir)
    queued = [queued_submission(sessions) for _ in range(3)]  # queued, never enqueued
    with sessions.begin() as session:
        admin_token = admin.issue(session, admin=True)

    def serve():
        port = free_port()
        process = subprocess.Popen(
            [sys.executable, "-m", "capeval.cli", "serve", "--database-url", database_url,
             "--port", str(port), "--no-demo"], cwd=tmp_path, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        return process, f"http://127.0.0.1:{port}"

    first, _ = serve()
    try:
        _wait_for(sessions, big, {Status.SCORING})  # found queued at start-up, now scoring
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=10)
    finally:
        first.kill()
    with sessions() as session:
        assert session.get(Submission, big).status is Status.SCORING
    second, url = serve()
    try:
        for submission_id in [big, *queued]:
            _wait_for(sessions, submission_id, {Status.SCORED, Status.FAILED}, timeout=180)
        health = _get(f"{url}/api/health", admin_token)
        assert health["status"] == "ok"
    finally:
        second.send_signal(signal.SIGTERM)
        second.communicate(timeout=30)
    _consistent(sessions, [big, *queued])
    with sessions() as session:
        attempts = {i: session.get(Submission, i).attempts for i in [big, *queued]}
    assert attempts[big] == 2 and all(attempts[i] == 1 for i in queued), attempts


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
@pytest.mark.slow
def test_jobs_queued_while_no_worker_runs_are_scored_when_one_starts(database_url, sessions):
    jobs = ProcrastinateQueue(database_url)
    jobs.ensure_schema()
    ids = [queued_submission(sessions) for _ in range(3)]
    jobs.enqueue(ids[0])
    # ids[1:] were committed but their defer was lost (the server died in between):
    assert jobs.recover() == 3  # a restarted server defers every unfinished one again
    jobs.close()
    worker = _worker(database_url, "--until-empty")
    out, _ = worker.communicate(timeout=120)
    assert worker.returncode == 0, out
    _consistent(sessions, ids)
    with sessions() as session:
        assert [session.get(Submission, i).attempts for i in ids] == [1, 1, 1]


def _get(url, token, timeout=30.0):
    deadline = time.monotonic() + timeout
    while True:
        try:
            return httpx.get(url, headers=bearer(token), timeout=5).json()
        except httpx.HTTPError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def test_a_server_shut_down_while_its_watchers_query_waits_for_them(
        database_url, sessions, monkeypatch):
    """Shutting down mid-query of the start-up warming (a worker thread's) ends after
    that query, not before: a query outliving the server deadlocked the teardown of a
    test's PostgreSQL database (CI, 2026-12-24)."""
    import threading

    from fastapi.testclient import TestClient

    from capeval.server import main
    from capeval.server.core.config import load_settings

    querying, done = threading.Event(), threading.Event()

    def slow_warming(session):
        querying.set()
        time.sleep(1.0)
        session.scalar(select(func.count(Submission.id)))
        done.set()
        return []

    monkeypatch.setattr(main, "leaderboards_asked_first", slow_warming)
    app = main.create_app(load_settings(database_url=database_url, queue="in-process",
                                        log_format="text"), configure_logs=False)
    with TestClient(app):
        assert querying.wait(10)
    assert done.is_set()
