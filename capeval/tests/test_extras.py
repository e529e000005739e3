"""The optional extras: a verb run without its extra says in one line which extra to
install (exit 2), and `capeval[server]` serves and scores on SQLite without PostgreSQL's
driver and queue (`capeval[postgres]`).

The commands run as a user runs them, in a subprocess; a missing package is simulated by
a sitecustomize.py that hides modules from every import finder, so that `import x` fails
and `importlib.util.find_spec("x")` returns None exactly as when x is not installed. (CI
also installs the built wheel into a clean virtualenv, where they are really absent.)
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from server_data import free_port

HIDE_MODULES = """\
import os
import sys

HIDDEN = set(filter(None, os.environ.get("CAPEVAL_TEST_HIDDEN_MODULES", "").split(",")))


class Hidden:
    '''Wraps an import finder: a hidden module (or a submodule of one) is not found.'''

    def __init__(self, finder):
        self.finder = finder

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in HIDDEN:
            return None
        return self.finder.find_spec(name, path, target)

    def __getattr__(self, attribute):
        return getattr(self.finder, attribute)


sys.meta_path[:] = [Hidden(finder) for finder in sys.meta_path]
"""

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"
POSTGRES_URL = "postgresql+psycopg://capeval@127.0.0.1:1/capeval"  # never reached
SERVER_MODULES = ("fastapi", "httpx", "procrastinate", "psycopg")
POSTGRES_MODULES = ("procrastinate", "psycopg")


@pytest.fixture
def without(tmp_path):
    """`without(*modules)`: the environment of a `capeval` run on which those modules are
    not installed."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(HIDE_MODULES)

    def env(*modules: str, **extra: str) -> dict[str, str]:
        base = {k: v for k, v in os.environ.items() if not k.startswith("CAPEVAL_")}
        path = os.pathsep.join(filter(None, [str(site), os.environ.get("PYTHONPATH")]))
        return {**base, "PYTHONPATH": path, "PYTHONUNBUFFERED": "1",
                "CAPEVAL_TEST_HIDDEN_MODULES": ",".join(modules), **extra}

    return env


def capeval(*args: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "capeval.cli", *args], env=env, cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def test_the_hiding_works(without, tmp_path):
    probe = "import importlib.util as u, sys; print(u.find_spec('psycopg')); import psycopg"
    out = subprocess.run([sys.executable, "-c", probe], env=without("psycopg"),
                         capture_output=True, text=True)
    assert out.stdout == "None\n" and "No module named 'psycopg'" in out.stderr


@pytest.mark.parametrize("args, hidden, extra, module", [
    (["serve", "--no-demo"], SERVER_MODULES, "server", "fastapi"),
    (["serve", "--no-demo", "--database-url", POSTGRES_URL], POSTGRES_MODULES, "postgres",
     "psycopg"),
    (["admin", "challenge", "list"], ("sqlalchemy",), "server", "sqlalchemy"),
    (["admin", "--database-url", POSTGRES_URL, "challenge", "list"], SERVER_MODULES,
     "postgres", "psycopg"),
    (["worker", "--database-url", POSTGRES_URL], SERVER_MODULES, "postgres", "psycopg"),
    (["worker", "--database-url", POSTGRES_URL], ("procrastinate",), "postgres",
     "procrastinate"),
    (["submit", "--token", "cpe_x", "--challenge", "coco-demo", str(RESULTS)],
     SERVER_MODULES, "client", "httpx"),
])
@pytest.mark.slow
def test_a_verb_without_its_extra_says_which_to_install_in_one_line(
        without, tmp_path, args, hidden, extra, module):
    out = capeval(*args, env=without(*hidden), cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert out.stdout == ""
    assert out.stderr == (f"capeval {args[0]}: needs the {extra} extra ({module} is not "
                          f"installed); pip install 'capeval[{extra}]'\n")


def test_the_procrastinate_queue_on_sqlite_without_it_names_the_postgres_extra(
        without, tmp_path):
    out = capeval("serve", "--no-demo", cwd=tmp_path,
                  env=without("procrastinate", CAPEVAL_QUEUE="procrastinate"))
    assert out.returncode == 2
    assert out.stderr.splitlines() == [
        "capeval serve: needs the postgres extra (procrastinate is not installed); "
        "pip install 'capeval[postgres]'"]


@pytest.mark.parametrize("args", [
    ["score", str(REFS), str(RESULTS)],
    ["score", str(REFS), str(RESULTS), "--metrics", "meteor"],
    ["serve", "--no-demo"],
])
def test_meteor_without_its_resources_is_one_line_naming_the_meteor_extra(
        without, tmp_path, args):
    out = capeval(*args, env=without("pycocoevalcap"), cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    [line] = out.stderr.splitlines()
    assert line.startswith("capeval: error: ") and "pip install 'capeval[meteor]'" in line
    assert "--metrics bleu,rouge_l,cider_d" in line  # the other way out


def test_scoring_without_meteor_needs_no_extra(without, tmp_path):
    out = capeval("score", str(REFS), str(RESULTS), "--metrics", "bleu,rouge_l,cider_d",
                  env=without("pycocoevalcap", *SERVER_MODULES), cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "1000 images scored" in out.stdout and "CIDEr-D" in out.stdout


@pytest.mark.slow
def test_the_server_extra_serves_and_scores_on_sqlite_without_postgresql_drivers(
        without, tmp_path):
    env = without(*POSTGRES_MODULES)
    port = free_port()
    server = subprocess.Popen([sys.executable, "-m", "capeval.cli", "serve", "--port",
                               str(port)], cwd=tmp_path, env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        banner = _read_until(server, "capeval server on")
        token = re.search(r"team 'demo' token \(shown once\): (\S+)", banner)[1]
        health = _get_when_up(f"{url}/api/health")
        assert health.status_code == 200
        assert health.json()["queue"] == "in-process"
        sample = tmp_path / "capeval-demo-results" / "captions_val2014_fakecap_results.json"
        submitted = capeval("submit", "--server", url, "--token", token, "--challenge",
                            "coco-demo", str(sample), "--wait", env=env, cwd=tmp_path)
        assert submitted.returncode == 0, submitted.stderr
        assert "scored" in submitted.stdout and "METEOR" in submitted.stdout
    finally:
        server.terminate()
        rest, _ = server.communicate(timeout=30)
    assert "Traceback" not in rest


def _read_until(process: subprocess.Popen, marker: str) -> str:
    lines = []
    for line in process.stdout:
        lines.append(line)
        if marker in line:
            return "".join(lines)
    raise AssertionError(f"the server stopped before saying {marker!r}:\n{''.join(lines)}")


def _get_when_up(url: str) -> httpx.Response:
    deadline = time.monotonic() + 30
    while True:
        try:
            return httpx.get(url, timeout=5)
        except httpx.TransportError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)
