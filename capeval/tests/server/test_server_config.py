"""Server settings: defaults, a TOML file, environment variables (which win)."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from capeval.server.core.config import load_settings


def test_defaults_are_the_embedded_server(monkeypatch):
    for name in ("DATABASE_URL", "QUEUE", "SETTINGS_FILE", "LOG_FORMAT"):
        monkeypatch.delenv(f"CAPEVAL_{name}", raising=False)
    settings = load_settings()
    assert settings.database_url == "sqlite:///capeval-server.db"
    assert settings.queue_kind == "in-process"
    assert load_settings(database_url="postgresql+psycopg://h/db").queue_kind == "procrastinate"


def test_a_settings_file_is_read_and_the_environment_wins(tmp_path, monkeypatch):
    path = tmp_path / "capeval.toml"
    path.write_text('database_url = "sqlite:///from-file.db"\nlog_format = "text"\n'
                    "max_upload_bytes = 1000\n")
    monkeypatch.setenv("CAPEVAL_LOG_FORMAT", "json")
    settings = load_settings(path)
    assert settings.database_url == "sqlite:///from-file.db"
    assert settings.max_upload_bytes == 1000
    assert settings.log_format == "json"


def test_bad_settings_name_the_problem(tmp_path, monkeypatch):
    path = tmp_path / "capeval.toml"
    path.write_text('databse_url = "sqlite:///typo.db"\n')
    with pytest.raises(ValidationError, match="databse_url"):
        load_settings(path)
    monkeypatch.setenv("CAPEVAL_QUEUE", "redis")
    with pytest.raises(ValidationError, match="queue"):
        load_settings()
    with pytest.raises(FileNotFoundError, match="no such settings file"):
        load_settings(tmp_path / "missing.toml")
