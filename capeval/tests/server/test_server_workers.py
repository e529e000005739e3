"""`capeval serve --workers N`: several server processes on one port (PostgreSQL), and
a clear refusal where the in-process queue cannot be shared (SQLite)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest
from test_server_faults import free_port


@pytest.mark.parametrize("database_url", ["sqlite"], indirect=True)
def test_several_processes_on_sqlite_are_refused_with_the_fix(database_url, tmp_path):
    out = subprocess.run([sys.executable, "-m", "capeval.cli", "serve", "--database-url",
                          database_url, "--workers", "2", "--no-demo"], capture_output=True,
                         text=True, cwd=tmp_path, timeout=60)
    assert out.returncode == 2
    assert "--workers 2 needs the procrastinate queue" in out.stderr
    assert "Fix: use PostgreSQL" in out.stderr and "\n" not in out.stderr.strip()


def _health(url: str) -> dict:
    # A new connection each time, so that the kernel may hand it to either process.
    with urllib.request.urlopen(f"{url}/api/health", timeout=10) as response:
        return json.loads(response.read())


@pytest.mark.slow
@pytest.mark.parametrize("database_url", ["postgresql"], indirect=True)
def test_two_server_processes_answer_on_one_port(database_url, sessions, tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    process = subprocess.Popen(
        [sys.executable, "-m", "capeval.cli", "serve", "--database-url", database_url,
         "--port", str(port), "--workers", "2", "--no-demo"], cwd=tmp_path,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 90
        answered: set[int] = set()
        while time.monotonic() < deadline and len(answered) < 2:
            try:
                health = _health(url)
                assert health["status"] == "ok" and health["queue"] == "procrastinate"
                answered.add(health["process"])
            except (urllib.error.URLError, ConnectionError):
                time.sleep(0.2)
        assert len(answered) == 2, answered
        assert process.pid not in answered  # the processes are uvicorn's workers
    finally:
        process.terminate()
        process.communicate(timeout=60)
