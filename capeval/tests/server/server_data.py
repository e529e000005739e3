"""Small server test data: references, results, a queued submission."""

from __future__ import annotations

from capeval.server.models import Challenge, Split, Status, Submission, Team, pack_json
from capeval.server.services.references import add_reference_set

REFS = {
    1: ["a dog runs on the grass", "a brown dog running", "dog in a park"],
    2: ["two people ride bikes", "cyclists on a road", "people riding bicycles"],
    3: ["a plate of food", "a meal on a table", "food served on a white plate"],
}
RESULTS = [{"image_id": 1, "caption": "a dog running on grass"},
           {"image_id": 2, "caption": "people riding bikes on a road"},
           {"image_id": 3, "caption": "a white plate with food"}]


def queued_submission(sessions, public=True, results=RESULTS, reference_sets=(("c5", REFS),)):
    """A queued submission in a challenge of its own."""
    with sessions.begin() as session:
        n = session.query(Challenge).count()
        split = Split(challenge=Challenge(slug=f"coco{n}", title="COCO"), name="val2014",
                      public=public)
        for name, refs in reference_sets:
            add_reference_set(session, split, name, refs)
        sub = Submission(team=Team(name=f"team {n}"), split=split, filename="r.json",
                         results=pack_json(results), num_captions=len(results))
        session.add(sub)
        session.flush()
        sub.advance(Status.VALIDATED)
        sub.advance(Status.QUEUED)
        return sub.id




#: References of the private split: words that appear nowhere else, so a test can look
#: for them in every response.
PRIVATE_REFS = {
    11: ["a quokka juggles xylophones", "quokka with a xylophone", "the xylophone quokka"],
    12: ["zeppelin over a marmalade lake", "a marmalade zeppelin", "lake of marmalade"],
    13: ["a narwhal plays the theremin", "theremin narwhal", "narwhal and theremin music"],
}
PRIVATE_RESULTS = [{"image_id": 11, "caption": "an animal with a musical instrument"},
                   {"image_id": 12, "caption": "an airship over a lake"},
                   {"image_id": 13, "caption": "a whale making music"}]
#: A second, larger reference set of the public split ("c40"-like: more refs, fewer images).
C40_REFS = {1: REFS[1] + ["a dog on grass", "a happy dog outside"],
            2: REFS[2] + ["bicycle riders on the street", "two cyclists"]}


def results_json(results=RESULTS) -> bytes:
    import json

    return json.dumps(results).encode()


def make_challenge(sessions, *, daily_limit=None, total_limit=None) -> dict[str, str]:
    """Challenge "coco": public val2014 (c5 and c40) and private test2014; teams alpha and
    beta; returns tokens {"alpha": ..., "beta": ..., "admin": ...}."""
    from capeval.server.services import admin

    with sessions.begin() as session:
        challenge = admin.create_challenge(session, "coco", "COCO Captions", "Caption images.")
        val = admin.add_split(session, challenge, "val2014", public=True,
                              daily_limit=daily_limit, total_limit=total_limit)
        test = admin.add_split(session, challenge, "test2014", public=False,
                               daily_limit=daily_limit, total_limit=total_limit)
        add_reference_set(session, val, "c5", REFS)
        add_reference_set(session, val, "c40", C40_REFS)
        add_reference_set(session, test, "c5", PRIVATE_REFS)
        tokens = {}
        for name in ("alpha", "beta"):
            tokens[name] = admin.issue(session, team=admin.create_team(session, name))
        tokens["admin"] = admin.issue(session, admin=True)
    return tokens


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


def zip_of(files: dict[str, bytes]) -> bytes:
    import io
    import zipfile

    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in files.items():
            archive.writestr(name, data)
    return buffer.getvalue()


def free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class running_server:
    """The real app under uvicorn on 127.0.0.1 (a free port) in a background thread:
    ``with running_server(url) as base_url: ...``; `.app` is the FastAPI app."""

    def __init__(self, database_url: str, **settings) -> None:
        from capeval.server.core.config import load_settings
        from capeval.server.main import create_app

        settings.setdefault("queue", "in-process")
        self.app = create_app(load_settings(database_url=database_url, log_format="text",
                                            **settings), configure_logs=False)

    def __enter__(self) -> str:
        import threading
        import time

        import uvicorn

        port = free_port()
        self._server = uvicorn.Server(uvicorn.Config(self.app, host="127.0.0.1", port=port,
                                                     log_config=None, access_log=False))
        self._thread = threading.Thread(target=self._server.run, daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 20
        while not self._server.started:
            if time.monotonic() > deadline or not self._thread.is_alive():
                raise RuntimeError("the server did not start")
            time.sleep(0.02)
        return f"http://127.0.0.1:{port}"

    def __exit__(self, *exc) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=20)
