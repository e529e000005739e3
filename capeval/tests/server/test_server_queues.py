"""Scoring queues: the in-process worker (SQLite, PostgreSQL) and procrastinate with two
worker processes sharing one queue (PostgreSQL)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from server_data import queued_submission

from capeval.server.models import Score, Status, Submission
from capeval.server.queues import InProcessQueue, ProcrastinateQueue, unfinished


def _outcome(sessions, ids):
    with sessions() as session:
        subs = [session.get(Submission, i) for i in ids]
        scores = {i: session.query(Score).filter_by(submission_id=i).count() for i in ids}
        return [(s.status, s.attempts) for s in subs], scores


def test_in_process_queue_scores_and_recovers_after_a_restart(sessions):
    ids = [queued_submission(sessions) for _ in range(4)]
    jobs = InProcessQueue(sessions)
    for i in ids[:2]:
        jobs.enqueue(i)
    jobs.join()
    jobs.close()
    statuses, _ = _outcome(sessions, ids)
    assert statuses[:2] == [(Status.SCORED, 1)] * 2 and statuses[2][0] is Status.QUEUED
    assert unfinished(sessions) == ids[2:]
    # a new server process: jobs queued before the restart are found and run once
    restarted = InProcessQueue(sessions)
    assert restarted.recover() == 2
    restarted.enqueue(ids[0])  # a duplicate delivery of a finished job changes nothing
    restarted.join()
    restarted.close()
    statuses, scores = _outcome(sessions, ids)
    assert statuses == [(Status.SCORED, 1)] * 4 and set(scores.values()) == {1}


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
@pytest.mark.slow
def test_procrastinate_two_worker_processes_share_the_queue(database_url, sessions):
    jobs = ProcrastinateQueue(database_url)
    jobs.ensure_schema()
    jobs.ensure_schema()  # idempotent
    ids = [queued_submission(sessions) for _ in range(8)]
    for i in ids:
        jobs.enqueue(i)
    jobs.close()
    workers = [subprocess.Popen(
        [sys.executable, "-m", "capeval.worker", "--database-url", database_url,
         "--until-empty"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"}) for _ in range(2)]
    deadline = time.monotonic() + 180
    for worker in workers:
        out, _ = worker.communicate(timeout=max(1.0, deadline - time.monotonic()))
        assert worker.returncode == 0, out
    statuses, scores = _outcome(sessions, ids)
    assert statuses == [(Status.SCORED, 1)] * len(ids)
    assert set(scores.values()) == {1}


def test_procrastinate_needs_postgresql(tmp_path):
    with pytest.raises(ValueError, match="needs PostgreSQL"):
        ProcrastinateQueue(f"sqlite:///{tmp_path / 'x.db'}")


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
@pytest.mark.slow
def test_the_app_on_postgresql_leaves_scoring_to_worker_processes(database_url, sessions):
    from fastapi.testclient import TestClient
    from server_data import bearer, make_challenge, results_json

    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    tokens = make_challenge(sessions)
    app = create_app(load_settings(database_url=database_url), configure_logs=False)
    with TestClient(app) as client:
        assert client.get("/api/health").json()["queue"] == "procrastinate"
        response = client.post("/api/challenges/coco/submissions",
                               headers=bearer(tokens["alpha"]),
                               files={"file": ("captions_val2014_x_results.json",
                                               results_json())})
        [sub] = response.json()["submissions"]
        worker = subprocess.run(
            [sys.executable, "-m", "capeval.worker", "--database-url", database_url,
             "--until-empty"], capture_output=True, text=True, timeout=120)
        assert worker.returncode == 0, worker.stdout + worker.stderr
        scored = client.get(f"/api/submissions/{sub['id']}", headers=bearer(tokens["alpha"]))
        assert scored.json()["status"] == "scored"
