"""Waiting for scores without polling: the status endpoint, the Server-Sent Events
stream, `capeval submit --wait` and the submission page, which learn of "scored" from
one open stream each."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest
from server_data import RESULTS, bearer, make_challenge, results_json
from test_server_leaderboard_cache import _run, _serve


def _upload(client, token):
    response = client.post("/api/challenges/coco/submissions", headers=bearer(token),
                           files={"file": ("captions_val2014_x_results.json",
                                           results_json(RESULTS))})
    assert response.status_code == 201, response.text
    return response.json()["submissions"][0]


def test_the_status_is_one_row_and_only_the_teams(server):
    client, tokens = server
    sub = _upload(client, tokens["alpha"])
    client.app.state.queue.join()
    status = client.get(f"/api/submissions/{sub['id']}/status",
                        headers=bearer(tokens["alpha"])).json()
    assert status["id"] == sub["id"] and status["status"] == "scored"
    assert set(status) == {"id", "status", "reason", "updated_at"}
    for path in ("status", "events"):
        other = client.get(f"/api/submissions/{sub['id']}/{path}",
                           headers=bearer(tokens["beta"]))
        assert other.status_code == 404, path
    assert client.get(f"/api/submissions/{sub['id']}/status").status_code == 401


def test_the_event_stream_tells_each_status_and_ends_once_scored(server):
    client, tokens = server
    sub = _upload(client, tokens["alpha"])
    statuses = []
    with client.stream("GET", f"/api/submissions/{sub['id']}/events",
                       headers=bearer(tokens["alpha"])) as response:
        assert response.headers["content-type"].startswith("text/event-stream")
        for line in response.iter_lines():
            if line.startswith("data:"):
                statuses.append(json.loads(line[5:])["status"])
    assert statuses[-1] == "scored" and len(statuses) == len(set(statuses)), statuses
    assert set(statuses) <= {"queued", "scoring", "scored"}


@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_submit_wait_learns_of_scored_from_one_stream(database_url, sessions, tmp_path):
    tokens = make_challenge(sessions)
    results = tmp_path / "captions_val2014_mine_results.json"
    results.write_bytes(results_json(RESULTS))
    process, url = _serve(database_url, tmp_path)
    try:
        out = subprocess.run(
            [sys.executable, "-m", "capeval.cli", "submit", "--server", url, "--challenge",
             "coco", str(results), "--wait"], capture_output=True, text=True, timeout=120,
            env={**os.environ, "CAPEVAL_TOKEN": tokens["alpha"]})
        assert out.returncode == 0, out.stderr
        assert "scored" in out.stdout
    finally:
        process.terminate()
        log = process.communicate(timeout=30)[0]
    sub_id = re.search(r"submission (\d+):", out.stdout)[1]
    paths = [json.loads(line).get("path") for line in log.splitlines()
             if line.startswith("{") and '"path"' in line]
    assert paths.count(f"/api/submissions/{sub_id}/events") == 1, paths
    # One read of the finished submission; no status polls.
    assert paths.count(f"/api/submissions/{sub_id}") == 1, paths
    assert f"/api/submissions/{sub_id}/status" not in paths


def test_the_watcher_outlives_a_failed_read_and_tells_the_next(server):
    """A database blip in the watcher's read is logged and read again at the next
    interval: the streams still learn of the change (the watcher once ended with it)."""
    import dataclasses

    import anyio

    from capeval.server.services.status_watcher import StatusWatcher, status_of

    client, tokens = server
    submission_id = _upload(client, tokens["alpha"])["id"]
    real = client.app.state.sessions
    calls = []

    def failing_once():
        calls.append(1)
        if len(calls) == 1:
            raise ConnectionError("the database is away for a moment")
        return real()

    with real() as session:  # as a stream saw it before scoring (scored by now, or soon)
        now = dataclasses.replace(status_of(session, submission_id)[1], status="queued")
    watcher = StatusWatcher(failing_once, interval=0.05)

    async def watch():
        async with anyio.create_task_group() as group:
            group.start_soon(watcher.run)
            seen = [status async for status in watcher.changes(now) if status is not None]
            group.cancel_scope.cancel()
        return seen

    seen = _run(watch(), timeout=60)
    assert len(calls) >= 2 and seen[-1].finished
