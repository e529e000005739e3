"""Caption collection campaigns: the caption rules, leases, quotas and many annotators
at once (SQLite and PostgreSQL, see the `database_url` fixture)."""

from __future__ import annotations

import threading
from collections import Counter
from datetime import timedelta

import pytest
from server_data import bearer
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
        assert cs.counts(session, campaign) == cs.Counts(images=2, slots=4, captions=1,
                                                         complete_images=0)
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
        assert cs.counts(session, campaign) == cs.Counts(images=2, slots=4, captions=4,
                                                         complete_images=2)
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


def _collect(session, campaign, captions: dict[int, list[str]]):
    """Every image's captions written by distinct annotators through claim and save."""
    annotators = [cs.annotator_for(session, cs.invite(session, campaign, f"a{i}"))
                  for i in range(campaign.captions_per_image)]
    session.commit()
    for annotator in annotators:
        while (slot := cs.claim(session, annotator)) is not None:
            image_id = slot.image.image_id
            cs.save_caption(session, annotator, slot.id, captions[image_id][slot.slot])
    session.commit()


CAPTIONS = {
    1: ["A brown dog lies asleep on a green sofa by the window",
        "A sleepy dog stretched out on the cushions of a couch",
        "A large dog naps on a sofa next to a sunny window"],
    2: ["Two people ride bicycles down a quiet road near the sea",
        "A pair of cyclists pedal along a coastal road at dusk",
        "Two bikers travel on a paved road beside the ocean"],
}


def test_a_campaign_becomes_references_with_a_human_row(sessions, tmp_path):
    import capeval
    from capeval.server.services import admin
    from capeval.server.services import campaign_references as cr
    from capeval.server.services.leaderboards import leaderboard

    with sessions() as session:
        campaign = _campaign(session, images=2, quota=3)
        _collect(session, campaign, CAPTIONS)
        exported = cr.export_annotations(session, campaign)
        path = tmp_path / "captions.json"
        path.write_text(__import__("json").dumps(exported))
        assert capeval.io.load_references(path) == CAPTIONS  # what `capeval score` reads
        assert len(cr.export_annotations(session, campaign, [2])["annotations"]) == 3
        challenge = admin.create_challenge(session, "new-bench", "New benchmark")
        split = admin.add_split(session, challenge, "test2026", public=False)
        c2 = cr.reference_set_from_campaign(session, split, "c2", campaign, 2)
        session.commit()
        refs = {i: caps[:2] for i, caps in CAPTIONS.items()}
        expected = capeval.evaluate(refs, {i: caps[2] for i, caps in CAPTIONS.items()})
        assert c2.refs_per_image == 2 and c2.campaign_id == campaign.id
        assert c2.human_scores == dict(expected.scores)
        (row,) = leaderboard(session, split, c2)
        assert row.baseline and row.team == "Human" and row.scores == c2.human_scores
        c3 = cr.reference_set_from_campaign(session, split, "c3", campaign, 3)
        assert c3.human_scores is None  # no caption left to hold out
        with pytest.raises(cs.CampaignError, match="no image has 4 captions"):
            cr.reference_set_from_campaign(session, split, "c4", campaign, 4)


def test_imported_captions_fill_slots_and_refuse_more_than_the_quota(sessions):
    from capeval.server.services import campaign_references as cr

    annotations = {"images": [{"id": 7}, {"id": 9}],
                   "annotations": [{"image_id": i, "id": n, "caption": c}
                                   for n, (i, c) in enumerate(
                                       [(7, GOOD), (9, GOOD), (7, GOOD + " today")])]}
    with sessions() as session:
        campaign = cs.create_campaign(session, "imported", "Imported", captions_per_image=3)
        stored = cr.import_captions(session, campaign, annotations,
                                    [{"image_id": 7, "caption": "x"},
                                     {"image_id": 9, "caption": "y"}])
        assert stored == 5
        assert cr.captions_by_image(session, campaign) == {
            7: [GOOD, GOOD + " today", "x"], 9: [GOOD, "y"]}
        with pytest.raises(cs.CampaignError, match="image 7: 2 captions to import but 0 "
                                                   "free slots"):
            cr.import_captions(session, campaign, annotations)


@pytest.mark.slow
def test_the_human_baseline_of_val2014_reproduces_the_official_scores(coco_data_dir, tmp_path):
    """refs4 and the held-out 5th caption imported as a campaign's captions with the
    organisers' commands: the leaderboard's Human row (the API) is the official
    heldout_human vs refs4 scores (shared/data README)."""
    from fastapi.testclient import TestClient

    from capeval.cli import main
    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    official = {"Bleu_1": 0.6341694742504445, "Bleu_2": 0.4378707249510168,
                "Bleu_3": 0.293944177376005, "Bleu_4": 0.19541973880063193,
                "METEOR": 0.2433343519257528, "ROUGE_L": 0.47077825750623326,
                "CIDEr": 0.8663690563473037}
    url = f"sqlite:///{tmp_path / 'server.db'}"
    for command in [
        # (refs4 has 5 or 6 references on 131 images: 7 slots take them all)
        ["campaign", "create", "val2014", "--title", "COCO val2014", "--captions-per-image",
         "7"],
        ["campaign", "import", "val2014", str(coco_data_dir / "captions_val2014_refs4.json"),
         "--held-out", str(coco_data_dir / "results_val2014_heldout_human.json")],
        ["challenge", "create", "coco", "--title", "COCO"],
        ["split", "add", "coco", "val2014", "--public"],
        ["campaign", "references", "val2014", "coco", "val2014", "c4"],
    ]:
        assert main(["admin", "--database-url", url, *command]) == 0, command
    app = create_app(load_settings(database_url=url, queue="in-process", log_format="text"),
                     configure_logs=False)
    with TestClient(app) as client:
        board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()
    (human,) = board["entries"]
    assert human["team"] == "Human" and human["baseline"]
    for metric, value in official.items():
        assert human["scores"][metric] == pytest.approx(value, rel=1e-12, abs=1e-15), metric


def test_the_annotators_api_needs_the_invitation_and_the_pages_token(server, sessions):
    from capeval.server.api.deps import csrf_token

    client, tokens = server
    with sessions() as session:
        campaign = _campaign(session, images=1, quota=1)
        token = cs.invite(session, campaign, "ann")
        session.commit()
    save = "/api/annotate/captions"
    assert client.post(save, json={"slot_id": 1, "caption": GOOD}).status_code == 401
    assert client.get(f"/annotate/start?invitation={token}x").status_code == 401
    page = client.get(f"/annotate/start?invitation={token}")  # sets the cookie
    assert page.status_code == 200 and 'id="caption-form"' in page.text
    slot_id = int(page.text.split('data-slot="')[1].split('"')[0])
    assert client.post(save, json={"slot_id": slot_id, "caption": GOOD}).status_code == 403
    headers = {"x-csrf-token": csrf_token(token)}
    short = client.post(save, json={"slot_id": slot_id, "caption": "A dog."}, headers=headers)
    assert short.status_code == 422 and short.json()["problems"][0]["rule"] == "min_words"
    assert client.post(save, json={"slot_id": 999, "caption": GOOD},
                       headers=headers).status_code == 404
    assert client.post(save, content=b"{not json", headers=headers).status_code == 422
    assert client.get(f"/annotate/images/{slot_id}").headers["content-type"] == "image/png"
    done = client.post(save, json={"slot_id": slot_id, "caption": GOOD}, headers=headers)
    assert done.status_code == 200 and done.json()["next"] == "/annotate"
    assert 'id="done"' in client.get("/annotate").text
    progress = "/api/campaigns/test-captions/progress"  # what the campaign page polls
    assert client.get(progress).status_code == 401
    assert client.get(progress, headers=bearer(tokens["alpha"])).status_code == 403
    assert client.get(progress, headers=bearer(tokens["admin"])).json() == {
        "captions": 1, "slots": 1, "images": 1, "complete_images": 1, "fraction": 1.0}
    assert client.get("/api/campaigns/nope/progress",
                      headers=bearer(tokens["admin"])).status_code == 404
    assert client.get("/campaigns/test-captions").status_code == 200  # a sign-in page
    assert "/signin" in str(client.get("/campaigns/test-captions").url)


def test_the_openapi_schema_lists_the_campaign_routes_with_their_models():
    from fastapi.testclient import TestClient

    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    app = create_app(load_settings(database_url="sqlite://", queue="in-process",
                                   log_format="text"), configure_logs=False)
    spec = TestClient(app).get("/api/openapi.json").json()  # served without a database

    def model(part: dict) -> str:
        return part["content"]["application/json"]["schema"]["$ref"].rsplit("/", 1)[1]

    save = spec["paths"]["/api/annotate/captions"]["post"]
    assert model(save["requestBody"]) == "CaptionIn"
    assert model(save["responses"]["200"]) == "CaptionSavedOut"
    assert model(save["responses"]["422"]) == "CaptionRefusedOut"
    assert {"401", "403", "404"} <= set(save["responses"])
    assert "x-csrf-token" in {p["name"] for p in save["parameters"]}
    progress = spec["paths"]["/api/campaigns/{slug}/progress"]["get"]
    assert model(progress["responses"]["200"]) == "CampaignProgressOut"
    schemas = spec["components"]["schemas"]
    assert set(schemas["CaptionSavedOut"]["properties"]) == {"saved", "next"}
    assert set(schemas["CaptionProblemOut"]["properties"]) == {"rule", "message"}
    assert set(schemas["CampaignProgressOut"]["properties"]) == {
        "captions", "slots", "images", "complete_images", "fraction"}
    # the pages stay out of it, and so does the captions' export (a page's download)
    assert not [path for path in spec["paths"] if not path.startswith("/api/")]
