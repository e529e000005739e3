"""The server tests' fixtures: a migrated database (SQLite, then PostgreSQL), sessions on
it, a running app with the test challenge, Chromium through Playwright, and where
screenshots go."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from prerequisites import missing

REPO_ROOT = Path(__file__).resolve().parents[3]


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
            missing("no PostgreSQL server: set CAPEVAL_TEST_POSTGRES_URL")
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
        missing(f"no Chromium at {CHROMIUM} (apt-get install chromium, or set "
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
