"""The JSON API end to end, on a SQLite file and on PostgreSQL: upload, scoring, scores,
per-image results, publication, leaderboards, limits, rescoring."""

from __future__ import annotations

import pytest
from server_data import (
    C40_REFS,
    PRIVATE_RESULTS,
    REFS,
    RESULTS,
    bearer,
    results_json,
    zip_of,
)

import capeval


def upload(client, token, name, data, **form):
    return client.post("/api/challenges/coco/submissions", headers=bearer(token),
                       files={"file": (name, data)}, data=form)


def scored(client, token, response):
    assert response.status_code == 201, response.text
    client.app.state.queue.join()
    return [client.get(f"/api/submissions/{s['id']}", headers=bearer(token)).json()
            for s in response.json()["submissions"]]


def test_health_and_me(server):
    client, tokens = server
    assert client.get("/api/health").json()["status"] == "ok"
    assert client.get("/api/me").json()["role"] is None
    me = client.get("/api/me", headers=bearer(tokens["alpha"])).json()
    assert (me["role"], me["team"]) == ("team", "alpha")
    assert client.get("/api/me", headers=bearer("cpe_wrong")).status_code == 401


def test_upload_is_scored_against_every_reference_set_like_the_library(server):
    client, tokens = server
    [sub] = scored(client, tokens["alpha"], upload(
        client, tokens["alpha"], "captions_val2014_mine_results.json", results_json()))
    assert sub["status"] == "scored" and sub["attempts"] == 1
    by_set = {s["reference_set"]: s for s in sub["scores"]}
    assert set(by_set) == {"c5", "c40"}
    results = {r["image_id"]: r["caption"] for r in RESULTS}
    expected_c5 = capeval.evaluate(REFS, results)
    expected_c40 = capeval.evaluate(C40_REFS, {i: results[i] for i in C40_REFS})
    assert by_set["c5"]["corpus"] == pytest.approx(dict(expected_c5.scores), abs=1e-12)
    assert by_set["c40"]["corpus"] == pytest.approx(dict(expected_c40.scores), abs=1e-12)
    assert "refs:c40:" in by_set["c40"]["signature"]

    per_image = client.get(by_set["c5"]["per_image_url"], headers=bearer(tokens["alpha"]))
    assert per_image.status_code == 200
    rows = {r["image_id"]: r for r in per_image.json()}
    assert rows[2]["CIDEr"] == pytest.approx(expected_c5.per_image[2]["CIDEr"], abs=1e-12)
    csv = client.get(by_set["c40"]["per_image_url"] + "&format=csv",
                     headers=bearer(tokens["alpha"]))
    lines = csv.text.strip().splitlines()
    assert lines[0].startswith("image_id,BLEU-1") and len(lines) == 1 + len(C40_REFS)
    assert "attachment" in csv.headers["content-disposition"]


def test_one_zip_submits_several_splits_and_private_ones_return_corpus_scores_only(server):
    client, tokens = server
    data = zip_of({"captions_val2014_mine_results.json": results_json(),
                   "captions_test2014_mine_results.json": results_json(PRIVATE_RESULTS)})
    subs = scored(client, tokens["alpha"], upload(client, tokens["alpha"], "mine.zip", data))
    by_split = {s["split"]: s for s in subs}
    assert set(by_split) == {"val2014", "test2014"}
    private = by_split["test2014"]
    assert private["status"] == "scored" and private["scores"][0]["corpus"]["CIDEr"] > 0
    assert private["scores"][0]["per_image_url"] is None
    response = client.get(f"/api/submissions/{private['id']}/per-image",
                          headers=bearer(tokens["alpha"]))
    assert response.status_code == 404 and "private" in response.json()["detail"]


def test_an_invalid_upload_reports_every_problem_and_stores_nothing(server):
    client, tokens = server
    name = "captions_val2014_bad_results.json"
    # Problems of the file itself (the loader's), all at once ...
    bad_file = [RESULTS[0], RESULTS[0], {"image_id": 3, "caption": 7}, {"caption": "x"}]
    response = upload(client, tokens["alpha"], name, results_json(bad_file))
    assert response.status_code == 422
    problems = response.json()["problems"]
    assert len(problems) == 3 and all(p.startswith(name) for p in problems)
    assert "second result for image 1" in problems[0] and "number 7" in problems[1]
    # ... and of its images against the split's, all at once.
    bad_images = [*RESULTS[:2], {"image_id": 999, "caption": "x"}]
    response = upload(client, tokens["alpha"], name, results_json(bad_images))
    text = "\n".join(response.json()["problems"])
    assert response.status_code == 422 and "999" in text and "no result: image id 3" in text
    assert client.get("/api/submissions", headers=bearer(tokens["alpha"])).json() == {
        "submissions": []}


def test_a_json_needs_its_split_from_its_name_or_the_form(server):
    client, tokens = server
    response = upload(client, tokens["alpha"], "results.json", results_json())
    assert response.status_code == 422 and "which split" in response.json()["detail"]
    response = upload(client, tokens["alpha"], "results.json", results_json(), split="val2014")
    assert response.status_code == 201
    response = upload(client, tokens["alpha"], "captions_val2015_x_results.json",
                      results_json())
    assert response.status_code == 422 and "no split 'val2015'" in response.json()["detail"]


def _publish(client, token, results, method):
    [sub] = scored(client, token, upload(client, token, "captions_val2014_x_results.json",
                                         results_json(results), method_name=method))
    response = client.post(f"/api/submissions/{sub['id']}/publication", headers=bearer(token))
    assert response.status_code == 200 and response.json()["published"]
    return sub


def test_leaderboards_rank_published_submissions_by_any_metric(server):
    client, tokens = server
    good = _publish(client, tokens["alpha"], RESULTS, "good")
    weak = [{"image_id": r["image_id"], "caption": "a thing"} for r in RESULTS]
    _publish(client, tokens["beta"], weak, "weak")
    board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()
    assert [e["team"] for e in board["entries"]] == ["alpha", "beta"]
    assert [e["rank"] for e in board["entries"]] == [1, 2]
    assert board["entries"][0]["method_name"] == "good"
    # Each score with its 95 % interval; SPICE (off on this server) a column of none.
    first = board["entries"][0]
    assert all(lower <= upper for lower, upper in first["intervals"].values())
    for key in ("ROUGE_L", "CIDEr"):  # means: their interval holds the score
        lower, upper = first["intervals"][key]
        assert lower <= first["scores"][key] <= upper, key
    assert set(first["intervals"]) == set(first["scores"]) and "SPICE" not in first["scores"]
    page = client.get("/challenges/coco/leaderboard").text
    assert 'class="ci" title="95% bootstrap interval [' in page and ">SPICE</a>" in page
    low_first = client.get("/api/challenges/coco/splits/val2014/leaderboard",
                           params={"sort": "Bleu_1", "order": "asc"}).json()
    assert [e["team"] for e in low_first["entries"]] == ["beta", "alpha"]
    c40 = client.get("/api/challenges/coco/splits/val2014/leaderboard",
                     params={"reference_set": "c40"}).json()
    assert c40["reference_set"] == "c40" and len(c40["entries"]) == 2
    assert client.get("/api/challenges/coco/splits/val2014/leaderboard",
                      params={"sort": "BLEU"}).status_code == 422

    # A new publication replaces the team's entry; unpublishing removes it.
    second = _publish(client, tokens["alpha"], RESULTS, "good v2")
    board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()
    assert [e["submission_id"] for e in board["entries"] if e["team"] == "alpha"] == [
        second["id"]]
    assert not client.get(f"/api/submissions/{good['id']}",
                          headers=bearer(tokens["alpha"])).json()["published"]
    client.delete(f"/api/submissions/{second['id']}/publication",
                  headers=bearer(tokens["alpha"]))
    board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()
    assert [e["team"] for e in board["entries"]] == ["beta"]


def test_a_reference_sets_human_baseline_is_ranked_among_the_teams(server, sessions):
    from sqlalchemy import select

    from capeval.server.models import ReferenceSet

    client, tokens = server
    _publish(client, tokens["alpha"], RESULTS, "good")
    weak = [{"image_id": r["image_id"], "caption": "a thing"} for r in RESULTS]
    _publish(client, tokens["beta"], weak, "weak")
    alpha = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()["entries"][0]
    with sessions() as session:  # as campaign_references stores one
        c5 = session.scalar(select(ReferenceSet).where(ReferenceSet.name == "c5"))
        c5.human_scores = {k: v / 2 for k, v in alpha["scores"].items()}
        session.commit()
    board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()["entries"]
    assert [(e["team"], e["baseline"]) for e in board] == [
        ("alpha", False), ("Human", True), ("beta", False)]
    assert board[1]["submission_id"] is None and board[1]["rank"] == 2
    page = client.get("/challenges/coco/leaderboard").text
    assert '<tr class="baseline"' in page and "<em>Human</em>" in page
    c40 = client.get("/api/challenges/coco/splits/val2014/leaderboard",
                     params={"reference_set": "c40"}).json()["entries"]
    assert [e["team"] for e in c40] == ["alpha", "beta"]  # c40 has no baseline


def test_equal_scores_share_a_rank(server):
    client, tokens = server
    _publish(client, tokens["alpha"], RESULTS, "a")
    _publish(client, tokens["beta"], RESULTS, "b")
    board = client.get("/api/challenges/coco/splits/val2014/leaderboard").json()
    assert [e["rank"] for e in board["entries"]] == [1, 1]


def test_only_scored_submissions_can_be_published_and_descriptions_are_checked(server):
    client, tokens = server
    response = upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                      results_json(), paper_url="javascript:alert(1)")
    assert response.status_code == 422 and "web address" in response.json()["detail"]
    [sub] = scored(client, tokens["alpha"], upload(
        client, tokens["alpha"], "captions_val2014_x_results.json", results_json()))
    with client.app.state.sessions.begin() as session:  # pretend it is still scoring
        from capeval.server.models import Status, Submission

        session.get(Submission, sub["id"]).status = Status.QUEUED
    response = client.post(f"/api/submissions/{sub['id']}/publication",
                           headers=bearer(tokens["alpha"]))
    assert response.status_code == 409
    patched = client.patch(f"/api/submissions/{sub['id']}", headers=bearer(tokens["alpha"]),
                           json={"method_name": "Show and Tell",
                                 "paper_url": "https://arxiv.org/abs/1411.4555"})
    assert patched.status_code == 200 and patched.json()["method_name"] == "Show and Tell"
    bad = client.patch(f"/api/submissions/{sub['id']}", headers=bearer(tokens["alpha"]),
                       json={"paper_url": "data:text/html,hi"})
    assert bad.status_code == 422


def test_limits_per_day_and_in_total_refuse_with_429_and_say_when(sessions, database_url):
    from fastapi.testclient import TestClient
    from server_data import make_challenge

    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    tokens = make_challenge(sessions, daily_limit=2, total_limit=3)
    app = create_app(load_settings(database_url=database_url, queue="in-process"),
                     configure_logs=False)
    with TestClient(app) as client:
        codes = [upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                        results_json()).status_code for _ in range(3)]
        assert codes == [201, 201, 429]
        refused = upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                         results_json())
        assert "next one is possible from" in refused.json()["detail"]
        # Another team and another split have their own counts.
        assert upload(client, tokens["beta"], "captions_val2014_x_results.json",
                      results_json()).status_code == 201
        assert upload(client, tokens["alpha"], "captions_test2014_x_results.json",
                      results_json(PRIVATE_RESULTS)).status_code == 201


def test_admin_rescoring_scores_finished_submissions_again(server):
    client, tokens = server
    [sub] = scored(client, tokens["alpha"], upload(
        client, tokens["alpha"], "captions_val2014_x_results.json", results_json()))
    assert client.post("/api/admin/challenges/coco/rescore",
                       headers=bearer(tokens["alpha"])).status_code == 403
    response = client.post("/api/admin/challenges/coco/rescore",
                           headers=bearer(tokens["admin"]))
    assert response.json() == {"queued": [sub["id"]]}
    client.app.state.queue.join()
    again = client.get(f"/api/submissions/{sub['id']}", headers=bearer(tokens["alpha"])).json()
    assert again["status"] == "scored" and again["attempts"] == 2
    assert again["scores"][0]["corpus"] == sub["scores"][0]["corpus"]


def test_challenges_describe_splits_and_reference_sets(server):
    client, _ = server
    [challenge] = client.get("/api/challenges").json()
    splits = {s["name"]: s for s in challenge["splits"]}
    assert splits["val2014"]["public"] and not splits["test2014"]["public"]
    assert [(r["name"], r["num_images"], r["refs_per_image"])
            for r in splits["val2014"]["reference_sets"]] == [("c5", 3, 3), ("c40", 2, 5)]
    assert client.get("/api/challenges/nope").status_code == 404
