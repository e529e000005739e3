"""Caption collection campaigns: the caption rules, leases, quotas and many annotators
at once (SQLite and PostgreSQL, see the `database_url` fixture)."""

from __future__ import annotations

import threading
from collections import Counter
from datetime import timedelta

import pytest
from sqlalchemy import select

from capeval.server.models import CaptionSlot, utcnow
from capeval.server.services import campaigns as cs
from capeval.server.services import caption_rules

GOOD = "A brown dog lies asleep on a green sofa by the window"
PNG = b"\x89PNG\r\n\x1a\n" + b"\0" * 16


def test_the_rules_refuse_what_the_instructions_forbid():
    assert caption_rules.problems(GOOD) == []
    assert [p.rule for p in caption_rules.problems("   ")] == ["empty"]
    short = caption_rules.problems("A dog on a sofa.")
    assert [p.rule for p in short] == ["min_words"] and "(this caption has 5)" in short[0].message
    assert [p.rule for p in caption_rules.problems(
        "There is a brown dog asleep on a green sofa today")] == ["there_is"]
    assert [p.rule for p in caption_rules.problems(
        "  there are two brown dogs asleep on a green sofa")] == ["there_is"]
    assert caption_rules.problems("Theres a brown dog asleep on a green sofa here") == []
    repeated = caption_rules.problems(GOOD.upper() + " !", others=[GOOD])
    assert [p.rule for p in repeated] == ["duplicate"]
    both = caption_rules.problems("There is a dog.", min_words=8)
    assert {p.rule for p in both} == {"min_words", "there_is"}


def test_flags_mark_captions_for_review_without_refusing_them():
    assert caption_rules.flags(GOOD) == []
    assert caption_rules.flags("A man named John rides a red bike down the hill") == [
        "possible proper name"]
    assert "quotation: what someone says?" in caption_rules.flags(
        'A woman holds a sign that says "stop" at the corner')
    assert caption_rules.flags("A boy will throw the ball to his dog in the park") == [
        "future or past?"]
    assert caption_rules.flags("A TV and a lamp stand in a small dark room") == []


def _campaign(session, images=3, quota=2, lease=600):
    campaign = cs.create_campaign(session, "test-captions", "Test", captions_per_image=quota,
                                  lease_seconds=lease)
    cs.add_images(session, campaign, [cs.NewImage(f"COCO_test2014_{i:012d}.png", data=PNG)
                                      for i in range(1, images + 1)])
    return campaign


def test_a_campaign_hands_out_each_image_to_distinct_annotators(sessions):
    with sessions() as session:
        campaign = _campaign(session, images=2, quota=2)
        tokens = [cs.invite(session, campaign, f"worker {i}") for i in range(3)]
        session.commit()
        assert [img.image_id for img in campaign.images] == [1, 2]
        annotators = [cs.annotator_for(session, t) for t in tokens]
        assert cs.annotator_for(session, "cpa_wrong") is None
        first = cs.claim(session, annotators[0])
        assert cs.claim(session, annotators[0]).id == first.id  # the page's slot again
        cs.save_caption(session, annotators[0], first.id, GOOD)
        second = cs.claim(session, annotators[0])
        assert second.image_id != first.image_id  # never the same image twice
        cs.save_caption(session, annotators[0], second.id, "A cat sits on a wooden fence "
                                                           "in the warm evening sun")
        assert cs.claim(session, annotators[0]) is None  # it has seen every image
        with pytest.raises(cs.CaptionRefused, match="already has this caption"):
            slot = cs.claim(session, annotators[1])
            cs.save_caption(session, annotators[1], slot.id, GOOD.lower())
        cs.save_caption(session, annotators[1], slot.id, "A small dog sleeps curled up on "
                                                         "the cushions of a couch")
        slot = cs.claim(session, annotators[1])
        cs.save_caption(session, annotators[1], slot.id, GOOD)
        assert cs.claim(session, annotators[2]) is None  # every slot is done
        session.commit()
        progress = cs.progress(session, campaign)
        assert (progress.images, progress.slots, progress.captions) == (2, 4, 4)
        assert progress.complete_images == 2 and progress.fraction == 1.0
        assert progress.per_annotator == {"worker 0": 2, "worker 1": 2}
        assert sum(progress.lengths.values()) == 4
        assert [s.image_id for s in cs.history(session, annotators[0])] == [
            first.image_id, second.image_id]


def test_an_abandoned_page_gives_its_image_back_and_its_late_caption_is_refused(sessions):
    with sessions() as session:
        campaign = _campaign(session, images=1, quota=1, lease=60)
        slow, quick = (cs.annotator_for(session, cs.invite(session, campaign, n))
                       for n in ("slow", "quick"))
        session.commit()
        start = utcnow()
        taken = cs.claim(session, slow, now=start)
        assert cs.claim(session, quick, now=start + timedelta(seconds=30)) is None
        again = cs.claim(session, quick, now=start + timedelta(seconds=61))
        assert again.id == taken.id and again.annotator_id == quick.id
        with pytest.raises(cs.CaptionRefused, match="went to another annotator"):
            cs.save_caption(session, slow, taken.id, GOOD)
        cs.save_caption(session, quick, again.id, GOOD)
        session.commit()
        stored = session.scalars(select(CaptionSlot)).all()
        assert [(s.annotator_id, s.caption) for s in stored] == [(quick.id, GOOD)]


def test_bad_requests_are_refused_with_the_reason(sessions, tmp_path):
    with sessions() as session:
        with pytest.raises(cs.CampaignError, match="slug"):
            cs.create_campaign(session, "Bad Slug", "x")
        campaign = _campaign(session)
        with pytest.raises(cs.CampaignError, match="has this image already"):
            cs.add_images(session, campaign, [cs.NewImage("COCO_test2014_000000000001.png",
                                                          data=PNG)])
        with pytest.raises(cs.CampaignError, match="not an image"):
            cs.add_images(session, campaign, [cs.NewImage("notes.txt", data=b"x")])
        with pytest.raises(cs.CampaignError, match="no images"):
            cs.add_folder(session, campaign, tmp_path)
        (tmp_path / "beach.jpg").write_bytes(b"jpeg")
        (image,) = cs.add_folder(session, campaign, tmp_path)
        assert image.image_id == 4 and image.path == str(tmp_path / "beach.jpg")
        annotator = cs.annotator_for(session, cs.invite(session, campaign, "a"))
        with pytest.raises(cs.CampaignError, match="no image slot 999"):
            cs.save_caption(session, annotator, 999, GOOD)


def test_twenty_annotators_at_once_never_exceed_a_quota(sessions):
    """20 pages, each with its own connection, claim and caption as fast as they can."""
    with sessions() as session:
        campaign = _campaign(session, images=12, quota=5)
        tokens = [cs.invite(session, campaign, f"worker {i}") for i in range(20)]
        session.commit()
    errors = []

    def annotate(token: str, worker: int) -> None:
        try:
            with sessions() as session:
                annotator = cs.annotator_for(session, token)
                for n in range(100):
                    slot = cs.claim(session, annotator)
                    session.commit()
                    if slot is None:
                        return
                    cs.save_caption(session, annotator, slot.id,
                                    f"Worker {worker} writes caption number {n} about "
                                    f"this busy street scene")
                    session.commit()
        except Exception as error:  # reported below, with the worker
            errors.append((worker, repr(error)))

    threads = [threading.Thread(target=annotate, args=(t, i)) for i, t in enumerate(tokens)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    with sessions() as session:
        slots = session.scalars(select(CaptionSlot)).all()
        per_image = Counter(s.image_id for s in slots if s.caption is not None)
        assert sorted(per_image.values()) == [5] * 12  # every quota met, none exceeded
        pairs = Counter((s.image_id, s.annotator_id) for s in slots)
        assert max(pairs.values()) == 1  # nobody captioned an image twice
        assert all(s.caption.startswith(f"Worker {s.annotator_id - 1} ") for s in slots)
