"""Receiving submissions: validation with the library's messages, size and limits."""

from __future__ import annotations

import json
from datetime import timedelta

import pytest
from server_data import REFS, RESULTS

from capeval.server.models import Challenge, Split, Status, Submission, Team, unpack_json
from capeval.server.services.references import add_reference_set
from capeval.server.services.submissions import (
    MAX_UPLOAD_BYTES,
    SubmissionRefused,
    Upload,
    receive,
)


@pytest.fixture
def split_and_team(sessions):
    with sessions.begin() as session:
        split = Split(challenge=Challenge(slug="coco", title="COCO"), name="val2014",
                      public=True, daily_limit=2, total_limit=3)
        add_reference_set(session, split, "c5", REFS)
        team = Team(name="team a")
        session.add_all([split, team])
    return split.id, team.id


def _receive(sessions, ids, data, filename="captions_val2014_x_results.json",
             max_bytes=MAX_UPLOAD_BYTES, **kw):
    split_id, team_id = ids
    with sessions.begin() as session:
        sub = receive(session, session.get(Team, team_id), session.get(Split, split_id),
                      Upload(filename, data, **kw), max_bytes=max_bytes)
        return sub.id


def _count(sessions):
    with sessions() as session:
        return session.query(Submission).count()


def test_a_valid_upload_is_stored_queued(sessions, split_and_team):
    sub_id = _receive(sessions, split_and_team, json.dumps(RESULTS).encode(),
                      method_name="my captioner")
    with sessions() as session:
        sub = session.get(Submission, sub_id)
        assert sub.status is Status.QUEUED and sub.num_captions == 3
        assert sub.method_name == "my captioner"
        assert unpack_json(sub.results) == RESULTS


@pytest.mark.parametrize("data, status, expected", [
    (b"[{\"image_id\": 1, \"caption\": ", 422, "JSON"),
    (json.dumps(RESULTS[:2]).encode(), 422, "1 of the 3 images in val2014 has no result"),
    (json.dumps([*RESULTS, {"image_id": 99, "caption": "x"}]).encode(), 422, "image id 99"),
    (json.dumps([*RESULTS, RESULTS[0]]).encode(), 422, "image_id 1"),
    (json.dumps([{"image_id": "one", "caption": 3}, *RESULTS[1:]]).encode(), 422, "results[0]"),
    (b"x" * 2000, 413, "more than the limit of 1,000"),
])
def test_bad_uploads_are_refused_with_every_problem_and_leave_no_trace(
        sessions, split_and_team, data, status, expected):
    with pytest.raises(SubmissionRefused) as refused:
        _receive(sessions, split_and_team, data, max_bytes=1000)
    assert refused.value.status == status
    assert expected in str(refused.value), str(refused.value)
    assert all(p.startswith("captions_val2014_x_results.json") for p in refused.value.problems)
    assert _count(sessions) == 0


def test_deeply_nested_json_is_refused_not_a_server_error(sessions, split_and_team):
    with pytest.raises(SubmissionRefused, match="nested too deeply") as refused:
        _receive(sessions, split_and_team, b"[" * 100_000 + b"]" * 100_000)
    assert refused.value.status == 422 and _count(sessions) == 0


def test_daily_and_total_limits(sessions, split_and_team):
    data = json.dumps(RESULTS).encode()
    _receive(sessions, split_and_team, data)
    _receive(sessions, split_and_team, data)
    with pytest.raises(SubmissionRefused, match="2 submissions to val2014 today") as refused:
        _receive(sessions, split_and_team, data)
    assert refused.value.status == 429 and _count(sessions) == 2
    with sessions.begin() as session:  # yesterday's submissions count only in the total
        for sub in session.query(Submission):
            sub.created_at = sub.created_at - timedelta(days=1)
    _receive(sessions, split_and_team, data)
    with pytest.raises(SubmissionRefused, match="all 3 submissions"):
        _receive(sessions, split_and_team, data)
    assert _count(sessions) == 3
