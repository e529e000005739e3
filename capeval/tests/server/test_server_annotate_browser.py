"""Caption collection in a real browser (Playwright driving Debian's Chromium): two
annotators open their invitations, see a rule broken and why, go back and forth, reload
in the middle of a caption and a lost connection without losing text; the organiser
watches the campaign reach 100 %, exports a file `capeval score` accepts, and uploads
more images (a file that is not one refuses the whole upload).
Screenshots go to $CAPEVAL_TEST_ARTIFACTS (default test-artifacts/)."""

from __future__ import annotations

import io
import json

import pytest
from playwright.sync_api import expect
from server_data import running_server

from capeval.cli import main
from capeval.server.services import admin
from capeval.server.services import campaigns as cs

FIRST = "A brown dog lies asleep on a green sofa by the window"
SECOND = "A red kite flies high over a sandy beach on a windy day"
WAIT = 20_000  # ms, for the pages' actions and expect() alike (a loaded CI machine is slow)


def _png(colour: tuple[int, int, int]) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.new("RGB", (96, 64), colour).save(out, format="PNG")
    return out.getvalue()


def _setup(sessions) -> dict[str, str]:
    with sessions() as session:
        campaign = cs.create_campaign(session, "bench", "New benchmark captions",
                                      captions_per_image=2)
        cs.add_images(session, campaign, [
            cs.NewImage("COCO_bench_000000000001.png", data=_png((200, 60, 40))),
            cs.NewImage("COCO_bench_000000000002.png", data=_png((40, 90, 200)))])
        tokens = {name: cs.invite(session, campaign, name) for name in ("ann", "bob")}
        tokens["organiser"] = admin.issue(session, admin=True)
        session.commit()
    return tokens


def _save(page, text: str) -> None:
    page.fill("#caption", text)
    page.click("#save")  # waits for the page's script to enable it


def _save_and_next(page, text: str | None = None) -> None:
    """Save `text` (None: what the box holds), then wait for the next image's page (or
    the last one's: none left); not for something the page being left has too, which
    would match before the save is in."""
    slot = page.locator("#caption-form").get_attribute("data-slot")
    if text is None:
        page.click("#save")
    else:
        _save(page, text)
    expect(page.locator(f"#caption-form:not([data-slot='{slot}']), #done")).to_be_visible(
        timeout=WAIT)


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
@pytest.mark.slow
def test_annotators_caption_and_the_organiser_exports_the_campaign(
        browser, sessions, database_url, tmp_path, artifacts):
    tokens = _setup(sessions)
    with running_server(database_url) as url:
        ann = browser.new_context(viewport={"width": 1200, "height": 800}).new_page()
        ann.set_default_timeout(WAIT)
        ann.goto(f"{url}/annotate/start?invitation={tokens['ann']}")
        ann.wait_for_url("**/annotate")
        assert "Do not start the sentences with" in ann.locator(".instructions").inner_text()
        assert ann.evaluate("document.querySelector('img.to-caption').naturalWidth") == 96
        first_slot = ann.locator("#caption-form").get_attribute("data-slot")

        problems = ann.locator("#problems")
        _save(ann, "A dog on a sofa.")  # refused in the browser, with the reason
        expect(problems).to_contain_text("at least 8 words (this caption has 5)", timeout=WAIT)
        _save(ann, "There is a dog asleep on a green sofa by the window")
        expect(problems).to_contain_text("Do not start with", timeout=WAIT)
        ann.screenshot(path=str(artifacts / "annotate_problem.png"), full_page=True)
        _save_and_next(ann, FIRST)
        expect(ann.locator("#progress")).to_contain_text("You have written 1 caption",
                                                         timeout=WAIT)

        ann.click("#previous")  # back to the first image, its caption there to correct
        ann.wait_for_url(f"**/annotate?slot={first_slot}")
        assert ann.input_value("#caption") == FIRST
        following = ann.locator("#next").get_attribute("href")
        ann.click("#next")
        ann.wait_for_url(lambda address: address.endswith(following))  # and its script ran
        ann.fill("#caption", "A blue wall with half a sentence")
        ann.reload()  # mid-caption: the text comes back
        assert ann.input_value("#caption") == "A blue wall with half a sentence"
        assert ann.locator("#draft-note").is_visible()
        _save_and_next(ann, SECOND)
        expect(ann.locator("#done")).to_be_visible(timeout=WAIT)  # both images captioned

        organiser = browser.new_context().new_page()  # watches from here on
        organiser.set_default_timeout(WAIT)
        organiser.goto(f"{url}/campaigns/bench")
        assert "/signin" in organiser.url
        organiser.fill("input[name=token]", tokens["organiser"])
        organiser.click("button[type=submit]")
        organiser.wait_for_url("**/campaigns/bench")
        assert "50%: 2 of 4 captions" in organiser.locator("#progress").inner_text()

        bob = browser.new_context().new_page()
        bob.set_default_timeout(WAIT)
        bob.route("**/static/annotate.js", lambda route: route.abort())
        bob.goto(f"{url}/annotate/start?invitation={tokens['bob']}")
        bob.wait_for_url("**/annotate")
        expect(bob.locator("#save")).to_be_disabled()  # no script: no native submit either
        bob.unroute("**/static/annotate.js")
        bob.reload()
        _save(bob, FIRST.lower())  # what only the server can check: a duplicate
        bob.wait_for_selector("#problems >> text=already has this caption")
        bob.route("**/api/annotate/captions", lambda route: route.abort())
        _save(bob, "A sleeping dog curled up on the cushions of a couch")
        bob.wait_for_selector("#problems >> text=could not be reached")
        bob.unroute("**/api/annotate/captions")
        bob.reload()
        assert bob.input_value("#caption") == "A sleeping dog curled up on the cushions of a couch"
        held = []  # the save of the restored text, held back: the form is frozen meanwhile
        bob.route("**/api/annotate/captions", held.append)
        slot = bob.locator("#caption-form").get_attribute("data-slot")
        bob.click("#save")
        expect(bob.locator("#caption")).not_to_be_editable(timeout=WAIT)
        expect(bob.locator("#save")).to_be_disabled(timeout=WAIT)
        while not held:  # the route's handler runs while this thread waits on the page
            bob.wait_for_timeout(20)
        held[0].continue_()
        bob.unroute("**/api/annotate/captions")
        expect(bob.locator(f"#caption-form:not([data-slot='{slot}'])")).to_be_visible(
            timeout=WAIT)
        expect(bob.locator("#caption")).to_have_value("", timeout=WAIT)  # the second image
        _save_and_next(bob, "A kite in the sky above people walking on the sand")
        expect(bob.locator("#done")).to_be_visible(timeout=WAIT)
        bob.screenshot(path=str(artifacts / "annotate_done.png"), full_page=True)

        # the page follows the annotators without a reload
        organiser.wait_for_selector("#progress >> text=100%")
        assert "100%: 4 of 4 captions, 2 of 2 images complete" in organiser.locator(
            "#progress").inner_text()
        organiser.reload()  # the tables are as of the page load
        assert organiser.locator("svg.histogram rect").count() >= 1
        organiser.screenshot(path=str(artifacts / "campaign.png"), full_page=True)
        with organiser.expect_download() as download:
            organiser.click("#export")
        exported = tmp_path / "captions_bench.json"
        download.value.save_as(exported)

        notes, more = tmp_path / "notes.txt", tmp_path / "COCO_bench_000000000003.png"
        notes.write_text("not an image")
        more.write_bytes(_png((30, 160, 70)))
        organiser.set_input_files("#upload-form input[type=file]", [str(more), str(notes)])
        organiser.click("#upload-form button")
        organiser.wait_for_selector("#upload-problems >> text=not an image this server shows")
        assert "4 of 4 captions" in organiser.locator("#progress").inner_text()  # none added
        organiser.set_input_files("#upload-form input[type=file]", [str(more)])
        organiser.click("#upload-form button")
        organiser.wait_for_selector("#notice >> text=added 1 image")
        assert "4 of 6 captions" in organiser.locator("#progress").inner_text()
    captions = json.loads(exported.read_text())
    assert len(captions["annotations"]) == 4
    results = tmp_path / "results.json"
    results.write_text(json.dumps([{"image_id": 1, "caption": "a dog on a sofa"},
                                   {"image_id": 2, "caption": "a kite over a beach"}]))
    assert main(["score", str(exported), str(results), "--metrics", "bleu,cider_d"]) == 0
    for name in ("annotate_problem.png", "annotate_done.png", "campaign.png"):
        assert (artifacts / name).stat().st_size > 5_000
