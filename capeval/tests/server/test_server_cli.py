"""The server's command-line verbs: admin (on a SQLite file), submit (against a running
server), serve's demo."""

from __future__ import annotations

import pytest
from server_data import RESULTS, results_json, running_server

from capeval.cli import main

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parents[2] / "examples"


def admin(url, *args):
    return main(["admin", "--database-url", url, *args])


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_admin_sets_up_a_challenge_and_says_what_is_wrong(database_url, capsys):
    refs = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
    assert admin(database_url, "challenge", "create", "coco", "--title", "COCO") == 0
    assert admin(database_url, "split", "add", "coco", "val2014", "--public",
                 "--daily-limit", "none") == 0
    assert admin(database_url, "references", "load", "coco", "val2014", "c5", str(refs)) == 0
    assert "1,000 images" in capsys.readouterr().out
    assert admin(database_url, "team", "create", "Show and Tell",
                 "--member", "Ada <ada@example.org>") == 0
    capsys.readouterr()
    assert admin(database_url, "token", "issue", "--team", "Show and Tell") == 0
    token = capsys.readouterr().out.strip()
    assert token.startswith("cpe_") and len(token) > 40
    assert admin(database_url, "challenge", "list") == 0
    listing = capsys.readouterr().out
    assert ("val2014 (public; limits none/day, 5 in total): c5 (1,000 images, up to 6 refs)"
            in listing)

    for args, message in [
        (("challenge", "create", "coco", "--title", "again"), "exists already"),
        (("split", "add", "nope", "val2014"), "no challenge 'nope' (challenges: coco)"),
        (("references", "load", "coco", "val2014", "c5", str(refs)), "has a reference set c5"),
        (("team", "create", "x", "--member", "no email"), "Name <email@example.org>"),
        (("token", "revoke", "cpe_zzzzzz"), "no live token"),
    ]:
        assert admin(database_url, *args) == 2
        assert message in capsys.readouterr().err
    assert admin(database_url, "token", "revoke", token[:10]) == 0


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_admin_runs_a_campaign_from_images_to_a_reference_set(database_url, tmp_path,
                                                              capsys):
    import json

    from capeval.server.core.db import make_engine, session_factory
    from capeval.server.services import campaigns

    folder = tmp_path / "images"
    folder.mkdir()
    for i in (1, 2):
        (folder / f"COCO_test2026_{i:012d}.jpg").write_bytes(b"jpeg")
    assert admin(database_url, "campaign", "create", "bench", "--title", "Bench",
                 "--captions-per-image", "2") == 0
    assert admin(database_url, "campaign", "images", "bench", str(folder)) == 0
    assert "added 2 images" in capsys.readouterr().out
    assert admin(database_url, "campaign", "invite", "bench", "ann", "bob") == 0
    tokens = [line.split("\t")[1] for line in capsys.readouterr().out.splitlines()]
    sessions = session_factory(make_engine(database_url))
    with sessions() as session:
        for n, token in enumerate(tokens):
            annotator = campaigns.annotator_for(session, token)
            while (slot := campaigns.claim(session, annotator)) is not None:
                campaigns.save_caption(session, annotator, slot.id,
                                       f"Annotator {n} sees a quiet street with parked cars "
                                       f"in image {slot.image.image_id}")
        session.commit()
    assert admin(database_url, "campaign", "progress", "bench") == 0
    report = capsys.readouterr().out
    assert "4 of 4 captions (100%), 2 of 2 images complete" in report
    assert "  ann: 2" in report and "words per caption:" in report
    out = tmp_path / "bench.json"
    assert admin(database_url, "campaign", "export", "bench", "-o", str(out)) == 0
    assert len(json.loads(out.read_text())["annotations"]) == 4
    assert admin(database_url, "challenge", "create", "bench", "--title", "Bench") == 0
    assert admin(database_url, "split", "add", "bench", "test2026") == 0
    capsys.readouterr()
    assert admin(database_url, "campaign", "references", "bench", "bench", "test2026",
                 "c1") == 0
    assert "2 images, human baseline CIDEr-D" in capsys.readouterr().out
    split_file = tmp_path / "split.json"
    split_file.write_text(json.dumps({"images": [{"id": 2}]}))
    assert admin(database_url, "campaign", "export", "bench", "-o", str(out),
                 "--images-of", str(split_file)) == 0
    assert {a["image_id"] for a in json.loads(out.read_text())["annotations"]} == {2}
    assert admin(database_url, "campaign", "references", "bench", "bench", "test2026",
                 "c1-two", "--images-of", str(split_file)) == 0
    assert "test2026 from bench: 1 image, human baseline" in capsys.readouterr().out
    for args, message in [
        (("campaign", "create", "bench", "--title", "again"), "exists already"),
        (("campaign", "images", "nope", str(folder)), "no campaign 'nope' (campaigns: bench)"),
        (("campaign", "images", "bench", str(tmp_path / "absent")), "no such file or folder"),
        (("campaign", "references", "bench", "bench", "test2026", "c9",
          "--refs-per-image", "9"), "no image has 9 captions"),
        (("campaign", "export", "bench", "-o", str(out), "--images-of", str(folder)),
         "cannot read it as JSON"),
    ]:
        assert admin(database_url, *args) == 2
        assert message in capsys.readouterr().err


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_submit_uploads_waits_and_publishes(database_url, sessions, tmp_path, capsys):
    from server_data import make_challenge

    tokens = make_challenge(sessions)
    good = tmp_path / "captions_val2014_mine_results.json"
    good.write_bytes(results_json(RESULTS))
    bad = tmp_path / "captions_val2014_bad_results.json"
    bad.write_bytes(b"[{\"image_id\": 1}]")
    with running_server(database_url) as url:
        common = ["submit", "--server", url, "--challenge", "coco"]
        assert main([*common, "--token", tokens["alpha"], str(good), "--publish",
                     "--method-name", "mine"]) == 0
        out = capsys.readouterr().out
        assert "scored" in out and "CIDEr-D" in out and "published" in out
        assert main([*common, "--token", tokens["alpha"], str(bad)]) == 2
        err = capsys.readouterr().err
        assert "422" in err and "caption" in err
        assert main([*common, "--token", "cpe_wrong", str(good)]) == 2
        assert "401" in capsys.readouterr().err
    assert main(["submit", "--challenge", "coco", "--token", "", str(good)]) == 2
    assert "no token" in capsys.readouterr().err


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_the_demo_challenge_scores_its_sample_submissions_like_the_official_demo(
        database_url, sessions, tmp_path):
    from fastapi.testclient import TestClient
    from server_data import bearer

    from capeval.server.core.config import load_settings
    from capeval.server.demo import create_demo
    from capeval.server.main import create_app

    demo = create_demo(sessions, tmp_path / "samples")
    assert create_demo(sessions, tmp_path / "samples") is None  # only on an empty database
    app = create_app(load_settings(database_url=database_url), configure_logs=False)
    with TestClient(app) as client:
        ids = []
        for sample in demo.samples:
            response = client.post("/api/challenges/coco-demo/submissions",
                                   headers=bearer(demo.team_token),
                                   files={"file": (sample.name, sample.read_bytes())})
            assert response.status_code == 201, response.text
            ids.append(response.json()["submissions"][0]["id"])
        app.state.queue.join()
        val, heldout = (client.get(f"/api/submissions/{i}", headers=bearer(demo.team_token))
                        .json() for i in ids)
    # fakecap on its 1,000 images: the official demo's scores (shared/data README).
    assert val["scores"][0]["corpus"]["Bleu_4"] == pytest.approx(0.1908290437674253, abs=1e-12)
    assert val["scores"][0]["corpus"]["CIDEr"] == pytest.approx(0.5997905185184199, abs=1e-12)
    assert heldout["split"] == "heldout" and heldout["scores"][0]["per_image_url"] is None
    # Its description names every metric it scores (it once said METEOR was left out).
    from sqlalchemy import select

    from capeval.evaluation import DISPLAY_NAMES
    from capeval.server.models import Challenge

    with sessions() as session:
        description = session.scalar(select(Challenge.description))
    scored = {DISPLAY_NAMES[key] for key in val["scores"][0]["corpus"]}
    assert "METEOR" in scored
    for name in scored:
        assert name in description or (name.startswith("BLEU-") and "BLEU-1..4" in description)


def test_serve_help_names_the_settings(capsys):
    with pytest.raises(SystemExit):
        main(["serve", "--help"])
    text = capsys.readouterr().out
    assert "CAPEVAL_DATABASE_URL" in text and "--no-demo" in text


@pytest.mark.slow
def test_serve_starts_with_the_demo_and_its_printed_token_works(tmp_path):
    import re
    import subprocess
    import sys

    import httpx
    from server_data import free_port

    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "capeval.cli", "serve", "--port",
                                str(port)], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True,
                               env={**__import__("os").environ, "PYTHONUNBUFFERED": "1"})
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if "capeval server on" in line:
                break
        text = "".join(lines)
        token = re.search(r"team 'demo' token \(shown once\): (\S+)", text)[1]
        assert f"http://127.0.0.1:{port}" in text
        assert (tmp_path / "capeval-server.db").is_file()
        assert (tmp_path / "capeval-demo-results" /
                "captions_val2014_fakecap_results.json").is_file()
        me = None
        for _ in range(100):
            try:
                me = httpx.get(f"http://127.0.0.1:{port}/api/me",
                               headers={"Authorization": f"Bearer {token}"}).json()
                break
            except httpx.HTTPError:
                __import__("time").sleep(0.1)
        assert me == {"role": "team", "team": "demo", "token_prefix": token[:10]}
    finally:
        process.terminate()
        process.communicate(timeout=30)


def test_bad_settings_are_an_error_message_not_a_traceback(tmp_path, capsys):
    typo = tmp_path / "typo.toml"
    typo.write_text('databse_url = "sqlite:///x.db"\n')
    for path, message in [(tmp_path / "nope.toml", "no such settings file"),
                          (typo, "databse_url: Extra inputs are not permitted")]:
        with pytest.raises(SystemExit) as exit_:
            main(["admin", "--settings", str(path), "challenge", "list"])
        assert exit_.value.code == 2
        err = capsys.readouterr().err
        assert message in err and str(path) in err
