"""The web pages in a real browser (Playwright driving Debian's Chromium): a team signs
in with its token, uploads a results file through the form, watches its status reach
"scored", publishes it and finds it on the leaderboard. Screenshots of the leaderboard
and the submission page are saved in $CAPEVAL_TEST_ARTIFACTS (default:
test-artifacts/ at the repository root)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from playwright.sync_api import expect
from server_data import RESULTS, make_challenge, results_json, running_server


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_team_submits_watches_it_score_publishes_and_finds_it_on_the_leaderboard(
        browser, sessions, database_url, tmp_path, artifacts):
    tokens = make_challenge(sessions)
    results = tmp_path / "captions_val2014_showtell_results.json"
    results.write_bytes(results_json(RESULTS))
    with running_server(database_url) as url:
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.set_default_timeout(20_000)

        page.goto(f"{url}/challenges/coco/submit")  # not signed in: sent to sign in
        assert "/signin" in page.url
        page.fill("input[name=token]", tokens["alpha"])
        page.click("button[type=submit]")
        page.wait_for_url("**/challenges/coco/submit")
        assert page.locator("header .who").inner_text() == "alpha"

        requested: list[str] = []
        page.on("request", lambda request: requested.append(request.url))
        page.set_input_files("input[name=file]", str(results))
        page.fill("input[name=method_name]", "Show and Tell")
        page.fill("textarea[name=description]", "CNN encoder, LSTM decoder, beam size 3")
        page.click("#submit-form button[type=submit]")
        page.wait_for_url("**/submissions")
        row = page.locator("#submissions tbody tr").first
        # The status changes from queued to scored without a manual reload; live.js then
        # reloads the page for the scores (the badge says "scored" before they are there).
        expect(row.locator("td.cider")).to_have_text(re.compile(r"^\d"), timeout=20_000)
        assert row.locator(".status").inner_text() == "scored"
        assert float(row.locator("td.cider").inner_text()) > 0
        # Told by its event stream (when it was unfinished at load), never by polling.
        assert not [u for u in requested if re.search(r"/api/submissions/\d+(/status)?$", u)]

        row.locator("a").first.click()
        page.wait_for_url("**/submissions/*")
        assert page.locator("table.scores tbody tr").count() == 2  # c5 and c40
        page.fill("input[name=paper_url]", "https://arxiv.org/abs/1411.4555")
        page.click("#publish-form button[value=publish]")
        page.wait_for_selector("p.published")
        page.screenshot(path=str(artifacts / "submission.png"), full_page=True)
        with page.expect_download() as download:
            page.click("text=CSV >> nth=0")
        lines = Path(download.value.path()).read_text().splitlines()
        assert lines[0].startswith("image_id,") and len(lines) == 1 + len(RESULTS)

        page.goto(f"{url}/challenges/coco/leaderboard")
        entry = page.locator("table.leaderboard tbody tr").first
        assert entry.locator("td").nth(1).inner_text() == "alpha"
        assert entry.locator("a").inner_text() == "Show and Tell"
        assert entry.locator("a").get_attribute("href") == "https://arxiv.org/abs/1411.4555"
        page.click("th >> text=BLEU-1")  # sort by another metric
        page.wait_for_url("**sort=Bleu_1**")
        assert page.locator("th.sorted").inner_text().startswith("BLEU-1")
        page.screenshot(path=str(artifacts / "leaderboard.png"), full_page=True)
        page.close()
    for name in ("submission.png", "leaderboard.png"):
        assert (artifacts / name).stat().st_size > 10_000


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_a_bad_file_shows_every_problem_on_the_form(browser, sessions, database_url,
                                                    tmp_path):
    tokens = make_challenge(sessions)
    bad = tmp_path / "captions_val2014_bad_results.json"
    bad.write_bytes(results_json([RESULTS[0], RESULTS[0], {"image_id": 3, "caption": 7}]))
    with running_server(database_url) as url:
        page = browser.new_page()
        page.goto(f"{url}/signin")
        page.fill("input[name=token]", tokens["beta"])
        page.click("button[type=submit]")
        page.goto(f"{url}/challenges/coco/submit")
        page.set_input_files("input[name=file]", str(bad))
        page.click("#submit-form button[type=submit]")
        problems = page.locator(".problems li")
        assert problems.count() == 2
        assert "second result for image 1" in problems.nth(0).inner_text()
        page.goto(f"{url}/submissions")
        assert page.locator(".empty").count() == 1  # nothing was stored
        page.close()


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_api_docs_render_from_the_servers_own_assets(browser, database_url, artifacts):
    # This machine is offline: docs that load Swagger UI or ReDoc from a CDN stay blank
    # here, and the waits below time out. Online, the list of requests still tells.
    with running_server(database_url) as url:
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        page.set_default_timeout(20_000)
        code = []  # every script, style sheet and API call the two pages make
        page.on("request", lambda request: code.append(request.url) if request.resource_type
                in ("script", "stylesheet", "fetch", "xhr") else None)

        page.goto(f"{url}/api/docs")  # Swagger UI
        health = page.locator(".opblock", has_text="/api/health")
        health.wait_for()
        assert page.locator(".info .title").inner_text().startswith("capeval evaluation server")
        assert "Health" in health.locator(".opblock-summary").inner_text()
        assert page.locator(".opblock").count() >= 10
        page.screenshot(path=str(artifacts / "api-docs.png"))

        page.goto(f"{url}/api/redoc")  # ReDoc: its menu, then the operation it shows
        page.locator("[role=menuitem]", has_text="Health").first.wait_for()
        assert page.locator("h1").first.inner_text().startswith("capeval evaluation server")
        assert page.get_by_text("200 when the database answers").count() >= 1
        page.close()
    assert f"{url}/api/openapi.json" in code
    assert any(u.endswith("/swagger-ui-bundle.js") for u in code)
    assert any(u.endswith("/redoc.standalone.js") for u in code)
    # Nothing from elsewhere (blob: URLs are ReDoc's own worker, made in the page; its
    # "API docs by Redocly" logo is an image from its CDN, missing offline, not code).
    assert [u for u in code if u.startswith("http") and not u.startswith(f"{url}/")] == []
