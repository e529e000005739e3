"""A client of the evaluation server's API (`capeval submit` uses it).

    client = Client("http://127.0.0.1:8000", token)
    [sub] = client.submit("coco-demo", "captions_val2014_mymethod_results.json")
    sub = client.wait(sub["id"])       # until scored or failed
    client.publish(sub["id"])

Needs httpx (`pip install capeval[client]`; the server extra has it too).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any


class ServerError(RuntimeError):
    """The server refused a request; `problems` lists what it said is wrong."""

    def __init__(self, status: int, message: str, problems: list[str]) -> None:
        super().__init__(message)
        self.status = status
        self.problems = problems


class Client:
    def __init__(self, server: str, token: str | None = None, timeout: float = 60.0) -> None:
        try:
            import httpx
        except ImportError:  # pragma: no cover - depends on the install
            raise ImportError("capeval submit needs httpx: pip install 'capeval[client]'") from None
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=server.rstrip("/"), headers=headers, timeout=timeout)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _request(self, method: str, path: str, **kwargs) -> Any:
        import httpx

        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.HTTPError as error:
            raise ServerError(0, f"cannot reach {self._http.base_url}: {error}", []) from None
        if response.status_code >= 400:
            try:
                body = response.json()
            except ValueError:
                body = {"detail": response.text[:500]}
            detail = body.get("detail", "")
            problems = body.get("problems") or ([detail] if isinstance(detail, str) else
                                                [str(d) for d in detail])
            raise ServerError(response.status_code,
                              f"{method} {path}: {response.status_code} {response.reason_phrase}",
                              problems)
        return response.json()

    def submit(self, challenge: str, path: str | Path, *, split: str | None = None,
               method_name: str = "", description: str = "",
               paper_url: str | None = None) -> list[dict]:
        path = Path(path)
        data = {"method_name": method_name, "description": description}
        if split:
            data["split"] = split
        if paper_url:
            data["paper_url"] = paper_url
        with path.open("rb") as f:
            body = self._request("POST", f"/api/challenges/{challenge}/submissions",
                                 files={"file": (path.name, f)}, data=data)
        return body["submissions"]

    def submission(self, submission_id: int) -> dict:
        return self._request("GET", f"/api/submissions/{submission_id}")

    def wait(self, submission_id: int, timeout: float = 3600.0) -> dict:
        """The submission once it is scored or failed (TimeoutError after `timeout` s),
        told by the server: one Server-Sent Events stream, no polling."""
        import httpx

        deadline = time.monotonic() + timeout
        path = f"/api/submissions/{submission_id}/events"
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                status = self._request("GET", f"/api/submissions/{submission_id}/status")
                raise TimeoutError(f"submission {submission_id} is still "
                                   f"{status['status']} after {timeout:.0f} s")
            try:
                # The stream says something at least every 15 s (a keep-alive comment).
                with self._http.stream("GET", path, timeout=httpx.Timeout(
                        min(remaining, 60.0), read=min(remaining, 30.0))) as response:
                    if response.status_code >= 400:
                        response.read()
                        self._request("GET", path)  # raises the server's error
                    for line in response.iter_lines():
                        if line.startswith("data:") and json.loads(line[5:])["status"] in (
                                "scored", "failed"):
                            return self.submission(submission_id)
            except httpx.ReadTimeout:
                continue  # the deadline is checked at the top
            except httpx.HTTPError as error:
                raise ServerError(0, f"cannot reach {self._http.base_url}: {error}",
                                  []) from None

    def publish(self, submission_id: int) -> dict:
        return self._request("POST", f"/api/submissions/{submission_id}/publication")

    def leaderboard(self, challenge: str, split: str, **params) -> dict:
        return self._request("GET", f"/api/challenges/{challenge}/splits/{split}/leaderboard",
                             params=params)
