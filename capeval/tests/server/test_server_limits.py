"""Hostile captions: refused at upload by their length; where an organiser raised that
limit, scored in a process of its own under a memory limit, so that the job ends failed
with its reason and every other submission is scored; and a job whose worker dies each
time is started a bounded number of times. On SQLite (the in-process queue of `capeval
serve`) and PostgreSQL (`capeval worker` processes)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest
from server_data import RESULTS, bearer, queued_submission, results_json

from capeval.server.core.config import load_settings
from capeval.server.models import Status, Submission
from capeval.server.queues import InProcessQueue, ProcrastinateQueue
from capeval.server.services.isolation import LimitExceeded, run_limited
from capeval.server.services.scoring import ScoringLimits, score_submission

#: 50 MB of real-looking text in one caption: what the issue's hostile upload sent.
HUGE = ("a man riding a bike down the street next to a red car " * 1_000_000)[:50_000_000]
#: Enough for any real submission, far too little for the 50 MB caption.
SMALL_MEMORY = 2 * 2**30


def _huge_results() -> list[dict]:
    return [{**RESULTS[0], "caption": HUGE}, *RESULTS[1:]]


def _status(sessions, submission_id) -> Submission:
    with sessions() as session:
        return session.get(Submission, submission_id)


def test_a_caption_over_the_limit_is_refused_at_upload_naming_its_image(server, sessions):
    client, tokens = server
    response = client.post("/api/challenges/coco/submissions", headers=bearer(tokens["alpha"]),
                           data={"split": "val2014"},
                           files={"file": ("results.json", results_json(_huge_results()))})
    assert response.status_code == 422, response.text
    problems = response.json()["problems"]
    assert problems == [
        "results.json: image_id 1: the caption has 50,000,000 characters, more than the "
        "limit of 2,000. Fix: submit one sentence per image"]
    with sessions() as session:
        assert session.query(Submission).count() == 0  # nothing stored, nothing counted


def test_the_caption_limit_is_a_setting(database_url, sessions):
    from fastapi.testclient import TestClient
    from server_data import make_challenge

    from capeval.server.main import create_app

    tokens = make_challenge(sessions)
    settings = load_settings(database_url=database_url, queue="in-process",
                             log_format="text", max_caption_chars=25)
    with TestClient(create_app(settings, configure_logs=False)) as client:
        response = client.post("/api/challenges/coco/submissions",
                               headers=bearer(tokens["alpha"]), data={"split": "val2014"},
                               files={"file": ("results.json", results_json())})
    assert response.status_code == 422
    # Of "a dog running on grass" (22), "people riding bikes on a road" (29) and "a white
    # plate with food" (23), one is over 25 characters.
    assert response.json()["problems"] == [
        "results.json: image_id 2: the caption has 29 characters, more than the limit of 25. "
        "Fix: submit one sentence per image"]


@pytest.mark.slow
def test_a_job_over_its_memory_limit_fails_alone_with_the_reason(database_url, sessions):
    huge = queued_submission(sessions, results=_huge_results())
    others = [queued_submission(sessions) for _ in range(2)]
    limits = ScoringLimits(memory_bytes=SMALL_MEMORY)
    if database_url.startswith("sqlite"):
        jobs = InProcessQueue(sessions, limits=limits)  # the thread of `capeval serve`
        for submission_id in [huge, *others]:
            jobs.enqueue(submission_id)
        jobs.join()
        jobs.close()
    else:
        _run_worker(database_url, [huge, *others], CAPEVAL_SCORING_MEMORY_BYTES=SMALL_MEMORY)
    failed = _status(sessions, huge)
    assert failed.status is Status.FAILED and failed.attempts == 1
    assert "ran out of memory" in failed.reason and "2 GiB" in failed.reason, failed.reason
    assert [_status(sessions, i).status for i in others] == [Status.SCORED, Status.SCORED]


def _run_worker(database_url: str, ids: list[int], **environment) -> str:
    """Enqueue `ids` and run one `capeval worker` until the queue is empty."""
    jobs = ProcrastinateQueue(database_url)
    jobs.ensure_schema()
    for submission_id in ids:
        jobs.enqueue(submission_id)
    jobs.close()
    worker = subprocess.run(
        [sys.executable, "-m", "capeval.worker", "--database-url", database_url,
         "--until-empty"], capture_output=True, text=True, timeout=300,
        env={**os.environ, "CAPEVAL_LOG_FORMAT": "text",
             **{k: str(v) for k, v in environment.items()}})
    assert worker.returncode == 0, worker.stdout + worker.stderr
    return worker.stdout + worker.stderr


def test_a_job_whose_worker_died_each_time_is_not_started_again(database_url, sessions):
    """Workers killed mid-job (out of the machine's memory, say) leave the submission
    `scoring`; each delivery after that counts one lost attempt, and at the limit the
    submission ends failed instead of killing the next worker."""
    limits = ScoringLimits(max_attempts=2)
    doomed = queued_submission(sessions)
    with sessions.begin() as session:  # the first worker claimed it, then died
        sub = session.get(Submission, doomed)
        sub.advance(Status.SCORING)
        sub.attempts = 1
    assert score_submission(sessions, doomed, limits) is Status.SCORED  # lost once: retried
    assert _status(sessions, doomed).lost_attempts == 1

    with sessions.begin() as session:  # rescored later, and its worker died twice
        sub = session.get(Submission, doomed)
        sub.advance(Status.QUEUED)
        sub.advance(Status.SCORING)
        sub.lost_attempts = 1
    assert score_submission(sessions, doomed, limits) is Status.FAILED
    sub = _status(sessions, doomed)
    assert sub.attempts == 2 and sub.lost_attempts == 2  # not started a third time
    assert "started 2 times and its worker died each time" in sub.reason, sub.reason

    with sessions.begin() as session:  # rescoring starts a new count
        session.get(Submission, doomed).advance(Status.QUEUED)
    assert score_submission(sessions, doomed, limits) is Status.SCORED
    assert _status(sessions, doomed).lost_attempts == 0


@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
@pytest.mark.slow
def test_a_worker_killed_on_every_attempt_gives_up_after_the_limit(database_url, sessions):
    """The real thing: each worker is killed while it scores the submission; after
    CAPEVAL_SCORING_MAX_ATTEMPTS of them the next worker fails it and scores the rest."""
    slow = queued_submission(sessions, results=[{**RESULTS[0], "caption": HUGE[:3_000_000]},
                                                *RESULTS[1:]])
    others = [queued_submission(sessions) for _ in range(2)]
    jobs = ProcrastinateQueue(database_url)
    jobs.ensure_schema()
    for submission_id in [slow, *others]:
        jobs.enqueue(submission_id)
    jobs.close()
    environment = {**os.environ, "CAPEVAL_LOG_FORMAT": "text",
                   "CAPEVAL_SCORING_MAX_ATTEMPTS": "2"}
    for attempt in (1, 2):
        worker = _worker(database_url, environment)
        try:
            _wait_until(lambda a=attempt: _status(sessions, slow).attempts == a)
        finally:
            worker.kill()
            worker.wait()
    survivor = _worker(database_url, environment)
    try:
        _wait_until(lambda: all(_status(sessions, i).status in (Status.SCORED, Status.FAILED)
                                for i in [slow, *others]))
    finally:
        survivor.terminate()
        survivor.wait(timeout=30)
    sub = _status(sessions, slow)
    assert sub.status is Status.FAILED and sub.attempts == 2, (sub.status, sub.reason)
    assert "started 2 times" in sub.reason
    assert [_status(sessions, i).status for i in others] == [Status.SCORED, Status.SCORED]


def _worker(database_url: str, environment: dict) -> subprocess.Popen:
    """A `capeval worker` that hands on the jobs of workers silent for a second."""
    return subprocess.Popen(
        [sys.executable, "-m", "capeval.worker", "--database-url", database_url,
         "--stalled-after", "1"], env=environment,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_until(condition, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError("the condition never held")
        time.sleep(0.02)


def test_the_job_process_reports_time_outs_and_errors():
    with pytest.raises(LimitExceeded, match=r"longer than the limit of 0\.5 seconds"):
        run_limited(time.sleep, (30,), memory_bytes=None, timeout_seconds=0.5)
    with pytest.raises(RuntimeError, match="ZeroDivisionError"):
        run_limited(divmod, (1, 0), memory_bytes=None, timeout_seconds=30)
    assert run_limited(divmod, (7, 2), memory_bytes=SMALL_MEMORY, timeout_seconds=30) == (3, 1)
    # What a big but ordinary job allocates is fine under the small limit.
    assert len(run_limited(json.dumps, ([HUGE[:1_000_000]],), memory_bytes=SMALL_MEMORY,
                           timeout_seconds=30)) > 1_000_000
