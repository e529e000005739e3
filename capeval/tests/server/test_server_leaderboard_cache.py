"""Leaderboards served from memory: the counter every leaderboard change bumps, the
cache that recomputes only when it moves, ETags, and two server processes on one
PostgreSQL database seeing each other's publications within a second."""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest
from server_data import RESULTS, bearer
from server_data import queued_submission as _queued
from test_server_faults import free_port

from capeval.server.models import LeaderboardVersion, Publication, Submission, Team
from capeval.server.services import admin
from capeval.server.services.leaderboard_cache import (
    IN_USE_SECONDS,
    LeaderboardCache,
    current_version,
)
from capeval.server.services.leaderboards import publish
from capeval.server.services.scoring import score_submission


def _version(sessions) -> int:
    with sessions() as session:
        return current_version(session)


def test_what_alters_a_leaderboard_bumps_the_counter_and_nothing_else_does(sessions):
    sub_id = _queued(sessions)
    before = _version(sessions)
    assert score_submission(sessions, sub_id).value == "scored"  # scores written
    after_scoring = _version(sessions)
    assert after_scoring > before
    with sessions.begin() as session:  # a status change alone, and a token: no bump
        session.get(Submission, sub_id).attempts += 1
        admin.issue(session, admin=True)
    assert _version(sessions) == after_scoring
    with sessions.begin() as session:
        publish(session, session.get(Submission, sub_id))
    published = _version(sessions)
    assert published > after_scoring
    with sessions.begin() as session:
        session.get(Submission, sub_id).description = "now with attention"
    assert _version(sessions) > published
    with sessions.begin() as session:
        session.get(Submission, sub_id).description = "now with attention"  # the same
    unchanged = _version(sessions)
    with sessions.begin() as session:
        session.get(Submission, sub_id).team.name = "renamed"
    assert _version(sessions) > unchanged
    with sessions.begin() as session:
        session.delete(session.query(Publication).one())
    assert _version(sessions) > unchanged + 1


def test_the_cache_recomputes_only_when_the_counter_moves(sessions):
    now = [0.0]
    cache = LeaderboardCache(sessions, check_seconds=0.5, clock=lambda: now[0])
    computed = []

    def compute(session):
        computed.append(1)
        return sorted(t.name for t in session.query(Team))

    assert cache.get("teams", compute)[1] == []
    assert cache.get("teams", compute)[1] == [] and len(computed) == 1
    # Another process's change: the counter bumped without this process's session.
    with sessions.begin() as session:
        session.connection().execute(
            LeaderboardVersion.__table__.update().values(value=LeaderboardVersion.value + 1))
        session.connection().execute(Team.__table__.insert().values(name="zeta"))
    assert cache.get("teams", compute)[1] == []  # not checked again yet: no database work
    now[0] += 0.5
    assert cache.get("teams", compute)[1] == ["zeta"] and len(computed) == 2
    # A change committed through a session of this process is seen at once.
    with sessions.begin() as session:
        session.add(Team(name="eta"))
    assert cache.get("teams", compute)[1] == ["eta", "zeta"]


def _run(coroutine, timeout: float | None = None):
    """asyncio.run in a thread of its own (the browser tests leave a loop in this one)."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coroutine).result(timeout)


def _teams(computed: list):
    def compute(session):
        computed.append(1)
        return sorted(t.name for t in session.query(Team))
    return compute


def test_the_reader_task_renews_the_leaderboards_in_use_before_any_request(sessions):
    """Requests never wait for the database while a leaderboard is kept: the reader task
    reads the counter, and when it moved recomputes what is in use, ahead of requests."""
    computed: list = []
    compute = _teams(computed)
    cache = LeaderboardCache(sessions, check_seconds=0.05)

    async def scenario():
        assert (await cache.aget("teams", compute))[1] == []
        task = asyncio.get_running_loop().create_task(cache.run())
        try:
            with sessions.begin() as session:  # raw statements: no leaderboard change seen
                session.connection().execute(LeaderboardVersion.__table__.update().values(
                    value=LeaderboardVersion.value + 1))
                session.connection().execute(Team.__table__.insert().values(name="zeta"))
            for _ in range(100):
                await asyncio.sleep(0.02)
                if len(computed) == 2:
                    break
            # Recomputed by the task, not by a request; and now answered from memory.
            assert len(computed) == 2
            assert cache.peek("teams")[1] == ["zeta"]
            for _ in range(5):  # the counter has not moved again: nothing recomputed
                await asyncio.sleep(0.05)
                assert cache.peek("teams") is not None
            assert len(computed) == 2
        finally:
            task.cancel()

    _run(scenario())


def test_a_change_committed_here_is_in_memory_when_the_commit_returns(sessions):
    """The committing request waits for the leaderboards in use to be recomputed, so its
    client sees its change at once and no other request has to wait for it."""
    computed: list = []
    compute = _teams(computed)
    now = [0.0]
    cache = LeaderboardCache(sessions, clock=lambda: now[0])
    assert cache.get("teams", compute)[1] == []
    with sessions.begin() as session:
        session.add(Team(name="eta"))
    assert cache.peek("teams")[1] == ["eta"] and len(computed) == 2
    # Leaderboards nobody asked for lately are left to the requests that want them.
    now[0] += IN_USE_SECONDS + 1
    with sessions.begin() as session:
        session.add(Team(name="theta"))
    assert cache.peek("teams") is None
    assert cache.get("teams", compute)[1] == ["eta", "theta"] and len(computed) == 3


def test_a_leaderboard_that_fails_is_forgotten_not_recomputed_at_each_change(sessions):
    """A split renamed away: the leaderboard computed before now raises. The first change
    after that tries it once and drops it; later changes do not try it again, and the
    next request for it gets the error itself (and nothing kept)."""
    attempts: list = []
    gone = [False]

    def compute(session):
        attempts.append(1)
        if gone[0]:
            raise LookupError("no such split")
        return session.query(Team).count()

    cache = LeaderboardCache(sessions)
    assert cache.get("split", compute)[1] == 0 and len(attempts) == 1
    gone[0] = True
    for name in ("eta", "theta", "iota"):
        with sessions.begin() as session:
            session.add(Team(name=name))
    assert len(attempts) == 2  # tried at the first change only
    assert cache.peek("split") is None
    with pytest.raises(LookupError):
        cache.get("split", compute)
    with sessions.begin() as session:
        session.add(Team(name="kappa"))
    assert len(attempts) == 3  # the request's own try; the change after it tries nothing


def test_a_reading_made_while_a_change_was_committed_here_is_not_trusted(
        sessions, monkeypatch):
    from capeval.server.services import leaderboard_cache

    cache = LeaderboardCache(sessions)
    assert cache.get("teams", _teams([]))[1] == []
    read = leaderboard_cache.current_version

    def read_then_a_local_commit(session):
        version = read(session)
        cache.expire()  # a change committed in this process after the row was read
        return version

    monkeypatch.setattr(leaderboard_cache, "current_version", read_then_a_local_commit)
    cache.refresh()
    assert cache.peek("teams") is None  # the next request reads the counter itself


def test_a_crowd_at_a_cold_leaderboard_takes_one_thread_not_one_each(sessions):
    calls = []

    class Counted(LeaderboardCache):
        def get(self, key, compute):
            calls.append(key)
            time.sleep(0.05)  # a computation slow enough for the crowd to gather
            return super().get(key, compute)

    cache = Counted(sessions)

    async def crowd():
        return await asyncio.gather(*(cache.aget("teams", _teams([])) for _ in range(50)))

    answers = _run(crowd())
    assert calls == ["teams"] and all(a == answers[0] for a in answers)


def test_the_reader_task_computes_the_leaderboards_asked_first_at_start_up(sessions):
    computed: list = []
    cache = LeaderboardCache(sessions, check_seconds=0.05)

    def asked_first(session):
        assert session.query(Team).count() == 0  # a session to list them from
        return [("teams", _teams(computed)), ("broken", lambda session: 1 / 0)]

    async def start():
        task = asyncio.get_running_loop().create_task(cache.run(warm=asked_first))
        for _ in range(100):
            await asyncio.sleep(0.02)
            if cache.peek("teams"):
                break
        task.cancel()

    _run(start())
    assert cache.peek("teams")[1] == [] and computed == [1]
    assert cache.peek("broken") is None  # its error is left to the request that asks


def test_the_json_leaderboard_has_an_etag_and_answers_304_while_unchanged(server):
    client, tokens = server
    url = "/api/challenges/coco/splits/val2014/leaderboard"
    first = client.get(url)
    etag = first.headers["etag"]
    assert first.headers["cache-control"] == "no-cache" and first.json()["entries"] == []
    again = client.get(url, headers={"If-None-Match": etag})
    assert again.status_code == 304 and again.content == b""
    upload = client.post("/api/challenges/coco/submissions", headers=bearer(tokens["alpha"]),
                         files={"file": ("captions_val2014_x_results.json",
                                         json.dumps(RESULTS).encode())})
    sub = upload.json()["submissions"][0]
    client.app.state.queue.join()
    client.post(f"/api/submissions/{sub['id']}/publication", headers=bearer(tokens["alpha"]))
    changed = client.get(url, headers={"If-None-Match": etag})
    assert changed.status_code == 200 and changed.headers["etag"] != etag
    assert [e["team"] for e in changed.json()["entries"]] == ["alpha"]


def _get(url: str, token: str | None = None) -> dict:
    request = urllib.request.Request(url, headers=bearer(token) if token else {})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.loads(response.read())


def _serve(database_url: str, tmp_path):
    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "capeval.cli", "serve", "--database-url", database_url,
         "--port", str(port), "--no-demo"], cwd=tmp_path, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            _get(f"{url}/api/challenges")
            return process, url
        except (urllib.error.URLError, ConnectionError):
            if time.monotonic() > deadline or process.poll() is not None:
                process.kill()
                raise RuntimeError(process.communicate()[0]) from None
            time.sleep(0.2)


@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_two_processes_serve_a_publication_made_in_either_within_a_second(
        database_url, sessions, tmp_path):
    sub = _queued(sessions)
    assert score_submission(sessions, sub).value == "scored"
    with sessions.begin() as session:
        submission = session.get(Submission, sub)
        token = admin.issue(session, team=submission.team)
        board = f"/api/challenges/{submission.split.challenge.slug}/splits/val2014/leaderboard"
    processes = [_serve(database_url, tmp_path) for _ in range(2)]
    try:
        for _, url in processes:  # both compute and keep the empty leaderboard
            assert _get(url + board)["entries"] == []
        request = urllib.request.Request(
            f"{processes[0][1]}/api/submissions/{sub}/publication", method="POST",
            headers=bearer(token))
        urllib.request.urlopen(request, timeout=10).close()
        published = time.monotonic()
        seen = None
        while time.monotonic() - published < 5:
            if _get(processes[1][1] + board)["entries"]:
                seen = time.monotonic() - published
                break
            time.sleep(0.05)
        assert seen is not None and seen < 1.0, seen
    finally:
        for process, _ in processes:
            process.terminate()
            process.communicate(timeout=30)
