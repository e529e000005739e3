"""Scoring a submission with the library, on SQLite and PostgreSQL."""

from __future__ import annotations

import pytest
from prerequisites import missing
from server_data import REFS, RESULTS
from server_data import queued_submission as _queued

import capeval
from capeval import metric_registry
from capeval.server.models import (
    Challenge,
    Score,
    Split,
    Status,
    Submission,
    unpack_json,
)
from capeval.server.services.references import add_reference_set
from capeval.server.services.scoring import (
    INTERVAL_RESAMPLES,
    INTERVAL_SEED,
    MIN_PRIVATE_INTERVAL_IMAGES,
    ScoringLimits,
    check_spice,
    score_submission,
)
from capeval.significance import confidence_intervals
from capeval.spice import Spice


def _scores(sessions, sub_id):
    with sessions() as session:
        sub = session.get(Submission, sub_id)
        rows = session.query(Score).filter_by(submission_id=sub_id).order_by(Score.id).all()
        return sub, [(r.reference_set.name, r.corpus, r.per_image, r.signature) for r in rows]


def test_public_split_scores_equal_the_library_and_keep_per_image(sessions):
    sub_id = _queued(sessions)
    assert score_submission(sessions, sub_id) is Status.SCORED
    sub, rows = _scores(sessions, sub_id)
    direct = capeval.evaluate(REFS, RESULTS)
    assert sub.status is Status.SCORED and sub.attempts == 1 and sub.reason is None
    [(name, corpus, per_image, signature)] = rows
    assert name == "c5" and corpus == direct.scores
    assert unpack_json(per_image) == {str(i): v for i, v in direct.per_image.items()}
    assert signature.startswith(direct.signature) and "|refs:c5:" in signature


def test_private_split_keeps_no_per_image_scores_and_c40_scores_its_subset(sessions):
    subset = {1: REFS[1] * 2, 3: REFS[3] * 2}
    sub_id = _queued(sessions, public=False, reference_sets=(("c5", REFS), ("c40", subset)))
    assert score_submission(sessions, sub_id) is Status.SCORED
    _, rows = _scores(sessions, sub_id)
    assert [r[0] for r in rows] == ["c5", "c40"]
    assert all(per_image is None for _, _, per_image, _ in rows)
    only = [r for r in RESULTS if r["image_id"] in subset]
    assert rows[1][1] == capeval.evaluate(subset, only).scores


def test_scored_exactly_once_and_a_crashed_job_is_redone(sessions):
    sub_id = _queued(sessions)
    assert score_submission(sessions, sub_id) is Status.SCORED
    assert score_submission(sessions, sub_id) is Status.SCORED  # a duplicate delivery
    sub, rows = _scores(sessions, sub_id)
    assert sub.attempts == 1 and len(rows) == 1
    # a worker that died mid-job leaves the submission in "scoring"; the retry redoes it
    other_id = _queued(sessions)
    with sessions.begin() as session:
        other = session.get(Submission, other_id)
        other.advance(Status.SCORING)
        other.attempts = 1
    assert score_submission(sessions, other_id) is Status.SCORED
    sub, rows = _scores(sessions, other_id)
    assert sub.attempts == 2 and len(rows) == 1


def test_failures_carry_a_reason_a_team_can_act_on(sessions):
    sub_id = _queued(sessions, results=RESULTS[:2])
    assert score_submission(sessions, sub_id) is Status.FAILED
    sub, rows = _scores(sessions, sub_id)
    assert "no caption for 1 of its 3 images (3)" in sub.reason and rows == []
    sub_id = _queued(sessions, reference_sets=())
    assert score_submission(sessions, sub_id) is Status.FAILED
    assert "no reference set" in _scores(sessions, sub_id)[0].reason


def test_reference_sets_are_checked_and_fingerprinted(sessions):
    with sessions.begin() as session:
        split = Split(challenge=Challenge(slug="c", title="C"), name="val2014")
        with pytest.raises(ValueError, match="no images"):
            add_reference_set(session, split, "c5", {})
        with pytest.raises(ValueError, match="without captions"):
            add_reference_set(session, split, "c5", {1: []})
        a = add_reference_set(session, split, "c5", REFS)
        b = add_reference_set(session, split, "c40", dict(REFS))
        assert a.checksum == b.checksum and len(a.checksum) == 64
        assert (a.num_images, a.refs_per_image) == (3, 3)


def _intervals(sessions, sub_id):
    with sessions() as session:
        return [r.intervals for r in session.query(Score).filter_by(submission_id=sub_id)
                .order_by(Score.id)]


def test_scores_keep_their_bootstrap_intervals_the_librarys(sessions):
    sub_id = _queued(sessions)
    assert score_submission(sessions, sub_id) is Status.SCORED
    [intervals] = _intervals(sessions, sub_id)
    expected = confidence_intervals(capeval.evaluate(REFS, RESULTS),
                                    resamples=INTERVAL_RESAMPLES, seed=INTERVAL_SEED)
    assert intervals == {k: [e.lower, e.upper] for k, e in expected.items()}
    assert all(lower <= upper for lower, upper in intervals.values())


def test_a_private_split_of_few_images_gets_no_interval_and_a_large_one_does(sessions):
    # Over 3 images a resample that draws one image three times is likely: its score
    # would be that image's own.
    sub_id = _queued(sessions, public=False)
    assert score_submission(sessions, sub_id) is Status.SCORED
    assert _intervals(sessions, sub_id) == [None]
    many = {i: REFS[1 + i % 3] for i in range(MIN_PRIVATE_INTERVAL_IMAGES)}
    results = [{"image_id": i, "caption": RESULTS[i % 3]["caption"]} for i in many]
    sub_id = _queued(sessions, public=False, results=results, reference_sets=(("c5", many),))
    assert score_submission(sessions, sub_id) is Status.SCORED
    [intervals] = _intervals(sessions, sub_id)
    assert set(intervals) == set(capeval.evaluate(many, results).scores)


def test_spice_switched_on_is_scored_and_a_worker_without_room_for_it_is_refused(sessions):
    from capeval.spice_resources import SpiceUnavailableError

    try:
        Spice()
    except SpiceUnavailableError as error:
        missing(str(error))
    limits = ScoringLimits(memory_bytes=None, spice=True)
    sub_id = _queued(sessions)
    assert score_submission(sessions, sub_id, limits) is Status.SCORED
    _, [(_, corpus, _, signature)] = _scores(sessions, sub_id)
    direct = capeval.evaluate(REFS, RESULTS, [*metric_registry.CORE_NAMES, "spice"])
    assert corpus == direct.scores and "SPICE" in corpus and "|spice:1.0" in signature
    with pytest.raises(SpiceUnavailableError, match="CAPEVAL_SCORING_MEMORY_BYTES allows"):
        check_spice(ScoringLimits(memory_bytes=4 * 2**30, spice=True))
    check_spice(ScoringLimits(memory_bytes=4 * 2**30, spice=False))  # off: nothing to check
