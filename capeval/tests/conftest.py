"""Shared fixtures: the COCO val2014 data and the official tool as an oracle.

Both skip where their prerequisite is missing (no data, no Java, no pycocoevalcap), so a
plain ``pytest`` passes on a machine without them; under CI (env ``CI`` set) a missing
prerequisite fails instead, so the differential tests can never silently stop running.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_COCO_DATA = REPO_ROOT.parent / "shared" / "data" / "coco-val2014"
DEFAULT_OFFICIAL_OUTPUTS = REPO_ROOT.parent / "shared" / "reference" / "official-outputs"


# METEOR's compiled resources: kept between local runs, away from the user's cache.
os.environ.setdefault("CAPEVAL_CACHE_DIR", str(REPO_ROOT / ".pytest_cache" / "capeval-cache"))


def _missing(reason: str):
    """Skip locally; fail loudly under CI, where every differential test must run."""
    if os.environ.get("CI"):
        pytest.fail(f"{reason} (CI is set, so this is an error, not a skip)", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def coco_data_dir() -> Path:
    """Folder of the COCO val2014 caption files (``CAPEVAL_COCO_DATA`` or shared/data)."""
    path = Path(os.environ.get("CAPEVAL_COCO_DATA", DEFAULT_COCO_DATA))
    if not (path / "captions_val2014.json").is_file():
        _missing(f"COCO val2014 data not found at {path} (set CAPEVAL_COCO_DATA)")
    return path


@pytest.fixture(scope="session")
def official_outputs_dir() -> Path:
    """Folder of recorded official outputs (``CAPEVAL_OFFICIAL_OUTPUTS`` or shared/reference)."""
    path = Path(os.environ.get("CAPEVAL_OFFICIAL_OUTPUTS", DEFAULT_OFFICIAL_OUTPUTS))
    if not (path / "ptb_edge_cases.jsonl").is_file():
        _missing(f"recorded official outputs not found at {path}")
    return path


@pytest.fixture(scope="session")
def java_available() -> bool:
    """True when Java and pycocoevalcap are both there; skips (or fails under CI) if not."""
    if shutil.which("java") is None:
        _missing("java is not on PATH: the official tokenizer cannot run")
    if importlib.util.find_spec("pycocoevalcap") is None:
        _missing("pycocoevalcap is not installed: the official tokenizer is missing")
    return True


@pytest.fixture(scope="session")
def meteor():
    """`capeval.Meteor` over the installed pycocoevalcap's resources (skips, or fails
    under CI, without them)."""
    import capeval

    try:
        return capeval.Meteor()
    except capeval.MeteorResourcesError as error:
        _missing(str(error))


@pytest.fixture(scope="session")
def official(java_available) -> Callable[[list[str]], list[str]]:
    """The official wrapper's tokenization, ``list[str] -> list[str]``, one JVM per call.

    Strictly aligned (see ``oracle.official_tokenize``); call it once per module
    on a whole batch, not once per caption.
    """
    from oracle import official_tokenize

    return official_tokenize


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path) -> str:
    """An empty database for the server, migrated to the newest revision: a SQLite file,
    then the PostgreSQL server named by CAPEVAL_TEST_POSTGRES_URL (CI starts one with
    `eval "$(.ci/start-postgres)"`; skipped locally, an error under CI, without it)."""
    from alembic import command

    from capeval.server.core.db import alembic_config, migrate

    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'server.db'}"
    else:
        url = os.environ.get("CAPEVAL_TEST_POSTGRES_URL", "")
        if not url:
            _missing("no PostgreSQL server: set CAPEVAL_TEST_POSTGRES_URL")
    command.downgrade(alembic_config(url), "base")  # whatever an aborted test left
    migrate(url)
    yield url
    command.downgrade(alembic_config(url), "base")


@pytest.fixture
def sessions(database_url):
    """A session factory on the `database_url` database."""
    from capeval.server.core.db import make_engine, session_factory

    engine = make_engine(database_url)
    yield session_factory(engine)
    engine.dispose()


@pytest.fixture
def server(sessions, database_url):
    """A running app (in-process scoring) on the `database_url` database with the
    challenge of `server_data.make_challenge`: yields (TestClient, tokens)."""
    from fastapi.testclient import TestClient
    from server_data import make_challenge

    from capeval.server.core.config import load_settings
    from capeval.server.main import create_app

    tokens = make_challenge(sessions)
    app = create_app(load_settings(database_url=database_url, queue="in-process",
                                   log_format="text"), configure_logs=False)
    with TestClient(app) as client:
        yield client, tokens


CHROMIUM = os.environ.get("CAPEVAL_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu",
                  "--disable-background-networking"]


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium driven by Playwright (CAPEVAL_CHROMIUM names another binary)."""
    if not Path(CHROMIUM).exists() and shutil.which(CHROMIUM) is None:
        _missing(f"no Chromium at {CHROMIUM} (apt-get install chromium, or set "
                 f"CAPEVAL_CHROMIUM)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
        yield browser
        browser.close()


@pytest.fixture
def artifacts() -> Path:
    """Where tests save what people should look at (screenshots): $CAPEVAL_TEST_ARTIFACTS,
    default test-artifacts/ at the repository root."""
    path = Path(os.environ.get("CAPEVAL_TEST_ARTIFACTS", REPO_ROOT / "test-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path
