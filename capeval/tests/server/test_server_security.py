"""Security: private references and private per-image scores are unreachable through
every route with every role; teams cannot touch each other's submissions; limits hold
under concurrent uploads; malicious uploads are refused and leave no trace; forms need
their CSRF token."""

from __future__ import annotations

import io
import json
import re
import zipfile
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from server_data import (
    PRIVATE_REFS,
    PRIVATE_RESULTS,
    bearer,
    make_challenge,
    results_json,
    running_server,
    zip_of,
)
from sqlalchemy import func, select

import capeval
from capeval.server.models import Submission

PRIVATE_WORDS = {w for caps in PRIVATE_REFS.values() for c in caps for w in c.split()
                 if len(w) > 6}


def _upload(client, token, name, data, **form):
    return client.post("/api/challenges/coco/submissions", headers=bearer(token),
                       files={"file": (name, data)}, data=form)


def _private_per_image_values() -> set[str]:
    """The first 12 characters of each private per-image score that could only come from
    a leak: long enough not to turn up by chance in a timestamp or an id (a short value
    like 0.6 would), and not equal to a corpus score, which the team may see."""
    report = capeval.evaluate(PRIVATE_REFS, {r["image_id"]: r["caption"]
                                             for r in PRIVATE_RESULTS})
    corpus = {repr(v)[:12] for v in report.scores.values()}
    values = {repr(v)[:12] for scores in report.per_image.values() for v in scores.values()}
    return {v for v in values if len(v) == 12} - corpus


def _fill(path: str, values: dict[str, str]) -> str:
    return re.sub(r"\{(\w+)\}", lambda m: values[m.group(1)], path)


@pytest.mark.slow
def test_no_route_reveals_private_references_or_private_per_image_scores(server):
    client, tokens = server
    sub = _upload(client, tokens["alpha"], "captions_test2014_x_results.json",
                  results_json(PRIVATE_RESULTS)).json()["submissions"][0]
    client.app.state.queue.join()
    client.post(f"/api/submissions/{sub['id']}/publication", headers=bearer(tokens["alpha"]))
    assert client.get(f"/api/submissions/{sub['id']}",
                      headers=bearer(tokens["alpha"])).json()["status"] == "scored"
    secrets = _private_per_image_values()
    assert PRIVATE_WORDS and secrets

    roles = {"anonymous": None, "bad token": "cpe_not-a-token", **tokens}
    spec = client.get("/api/openapi.json").json()
    pages = [path for path, r in _routes(client.app.routes)
             if getattr(r, "include_in_schema", True) is False and "GET" in r.methods]
    assert {"/", "/challenges/{slug}/leaderboard", "/annotate", "/campaigns/{slug}"} <= set(
        pages)
    values = {"slug": "coco", "split": "test2014", "submission_id": str(sub["id"]),
              "slot_id": "1"}
    queries = ["", "?reference_set=c5", "?format=csv", "?split=test2014",
               "?split=test2014&reference_set=c5&format=csv"]
    seen = 0
    for role, token in roles.items():
        headers = bearer(token) if token else {}
        client.cookies.clear()
        for path, methods in spec["paths"].items():
            for method in methods:
                for query in queries:
                    response = client.request(method.upper(), _fill(path, values) + query,
                                              headers=headers)
                    _assert_clean(response, secrets, f"{role} {method} {path}{query}")
                    seen += 1
        if token:  # the pages, signed in with the cookie
            client.cookies.set("capeval_token", token)
        for path in pages:
            for query in queries:
                response = client.get(_fill(path, values) + query)
                _assert_clean(response, secrets, f"{role} GET {path}{query}")
                seen += 1
    assert seen > 300  # the walk really covered the routes


def _routes(routes, prefix: str = ""):
    """(path, route) of every route, through included routers (FastAPI keeps those as
    routers of their own in `app.routes`)."""
    for route in routes:
        inner = getattr(route, "original_router", None)
        if inner is not None:
            yield from _routes(inner.routes, prefix + route.include_context.prefix)
        elif hasattr(route, "methods"):
            yield prefix + route.path, route


def _assert_clean(response, secrets: set[str], what: str) -> None:
    assert response.status_code < 500, f"{what}: {response.status_code} {response.text[:300]}"
    text = response.text
    leaked = [w for w in PRIVATE_WORDS if w in text] + [s for s in secrets if s in text]
    assert not leaked, f"{what} leaks {leaked}"


def test_a_team_cannot_read_or_change_another_teams_submissions(server):
    client, tokens = server
    [sub] = _upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                    results_json(), method_name="alpha's").json()["submissions"]
    client.app.state.queue.join()
    beta = bearer(tokens["beta"])
    sid = sub["id"]
    attempts = [client.get(f"/api/submissions/{sid}", headers=beta),
                client.get(f"/api/submissions/{sid}/per-image", headers=beta),
                client.patch(f"/api/submissions/{sid}", headers=beta, json={"method_name": "x"}),
                client.post(f"/api/submissions/{sid}/publication", headers=beta),
                client.delete(f"/api/submissions/{sid}/publication", headers=beta)]
    client.post("/signin", data={"token": tokens["beta"]})  # and in the browser
    attempts.append(client.get(f"/submissions/{sid}"))
    assert [r.status_code for r in attempts] == [404] * 6
    assert client.get("/api/submissions", headers=beta).json() == {"submissions": []}
    mine = client.get(f"/api/submissions/{sid}", headers=bearer(tokens["alpha"])).json()
    assert mine["method_name"] == "alpha's" and not mine["published"]


def test_limits_hold_under_concurrent_uploads(sessions, database_url):
    make_challenge(sessions, daily_limit=3, total_limit=None)
    with sessions() as session:
        from capeval.server.services.admin import get_team, issue

        token = issue(session, team=get_team(session, "alpha"))
        session.commit()
    with running_server(database_url) as url:
        def attempt(_):
            with httpx.Client(base_url=url, headers=bearer(token), timeout=60) as http:
                return http.post("/api/challenges/coco/submissions", files={
                    "file": ("captions_val2014_x_results.json", results_json())}).status_code

        with ThreadPoolExecutor(max_workers=10) as pool:
            codes = sorted(pool.map(attempt, range(10)))
    assert codes == [201] * 3 + [429] * 7
    with sessions() as session:
        assert session.scalar(select(func.count(Submission.id))) == 3


def _bomb() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as archive:
        archive.writestr("captions_val2014_bomb_results.json", b"[" + b" " * 80_000_000 + b"]")
    return buffer.getvalue()


MALICIOUS = {
    "zip bomb": ("bomb.zip", _bomb(), 413),
    "path traversal": ("evil.zip", zip_of({"../captions_val2014_x_results.json":
                                           results_json()}), 422),
    "absolute path": ("evil.zip", zip_of({"/etc/captions_val2014_x_results.json":
                                          results_json()}), 422),
    "not JSON": ("captions_val2014_x_results.json", b"\x89PNG\r\n\x1a\n...", 422),
    "deeply nested JSON": ("captions_val2014_x_results.json", b"[" * 100_000 + b"]" * 100_000,
                           422),
    "damaged zip": ("x.zip", zip_of({"captions_val2014_x_results.json": results_json()})[:60],
                    422),
    "JSON of the wrong shape": ("captions_val2014_x_results.json",
                                json.dumps({"images": []}).encode(), 422),
}


@pytest.mark.parametrize("case", MALICIOUS)
def test_malicious_uploads_are_refused_and_leave_no_trace(server, case):
    client, tokens = server
    name, data, status = MALICIOUS[case]
    response = _upload(client, tokens["alpha"], name, data)
    assert response.status_code == status, response.text
    assert response.json()["problems"]
    with client.app.state.sessions() as session:
        assert session.scalar(select(func.count(Submission.id))) == 0
    assert client.get("/api/health").status_code == 200  # and the server is fine


def test_a_body_over_the_limit_is_refused_before_it_is_read(sessions, database_url):
    from fastapi.testclient import TestClient

    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    tokens = make_challenge(sessions)
    app = create_app(load_settings(database_url=database_url, queue="in-process",
                                   max_upload_bytes=1000), configure_logs=False)
    with TestClient(app) as client:
        response = _upload(client, tokens["alpha"], "x.json", b"[" + b" " * 3_000_000 + b"]")
        assert response.status_code == 413
        small = _upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                        b"[" + b" " * 2000 + b"]")
        assert small.status_code == 413 and "1,000" in small.json()["detail"]


def test_forms_need_the_csrf_token_and_the_cookie_cannot_write_through_the_api(server):
    client, tokens = server
    client.post("/signin", data={"token": tokens["alpha"]})
    assert client.cookies.get("capeval_token")
    no_csrf = client.post("/challenges/coco/submit", data={"split": "val2014"},
                          files={"file": ("r.json", results_json())})
    assert no_csrf.status_code == 403
    via_api = client.post("/api/challenges/coco/submissions",
                          files={"file": ("captions_val2014_x_results.json", results_json())})
    assert via_api.status_code == 401  # the cookie alone is not a credential for writes
    assert client.get("/api/me").json()["team"] == "alpha"  # but it is for reads
    with client.app.state.sessions() as session:
        assert session.scalar(select(func.count(Submission.id))) == 0


def test_sign_in_refuses_bad_tokens_and_redirects_only_within_the_site(server):
    client, tokens = server
    assert client.post("/signin", data={"token": "cpe_nope"}).status_code == 401
    response = client.post("/signin", data={"token": tokens["alpha"],
                                            "next": "//evil.example/x"},
                           follow_redirects=False)
    assert response.headers["location"] == "/submissions"
    cookie = response.headers["set-cookie"].lower()
    assert "httponly" in cookie and "samesite=strict" in cookie


def test_revoked_tokens_stop_working(server):
    client, tokens = server
    from capeval.server.services.admin import revoke

    prefix = tokens["beta"][:10]
    with client.app.state.sessions.begin() as session:
        assert revoke(session, prefix) == 1
    assert client.get("/api/me", headers=bearer(tokens["beta"])).status_code == 401


def test_team_supplied_text_is_escaped_on_the_pages(server):
    client, tokens = server
    script = "<script>alert('x')</script>"
    [sub] = _upload(client, tokens["alpha"], "captions_val2014_x_results.json",
                    results_json(), method_name=script, description=script).json()["submissions"]
    client.app.state.queue.join()
    client.post(f"/api/submissions/{sub['id']}/publication", headers=bearer(tokens["alpha"]))
    page = client.get("/challenges/coco/leaderboard").text
    assert script not in page and "&lt;script&gt;" in page
