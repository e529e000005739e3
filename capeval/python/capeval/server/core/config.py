"""Server settings: defaults, then a TOML settings file, then environment variables.

Every setting has an environment variable ``CAPEVAL_<NAME>`` (``CAPEVAL_DATABASE_URL``,
``CAPEVAL_QUEUE``, ...). A settings file (TOML, the same names in lower case at the top
level) is read from the path in ``CAPEVAL_SETTINGS_FILE`` or given to `load_settings`;
environment variables win over it, and keyword arguments over both.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from capeval.server.services.scoring import DEFAULT_LIMITS as _LIMITS
from capeval.server.services.submissions import MAX_CAPTION_CHARS, MAX_UPLOAD_BYTES


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="CAPEVAL_", extra="forbid")

    database_url: str = Field(
        "sqlite:///capeval-server.db",
        description="SQLAlchemy URL: a SQLite file (the default) or "
                    "postgresql+psycopg://user:password@host/db")
    queue: Literal["auto", "in-process", "procrastinate"] = Field(
        "auto", description="where scoring jobs wait: auto = in-process for SQLite, "
                            "procrastinate (separate `capeval worker` processes) for PostgreSQL")
    max_upload_bytes: int = Field(MAX_UPLOAD_BYTES, gt=0,
                                  description="largest upload accepted, zips unpacked included")
    max_caption_chars: int = Field(MAX_CAPTION_CHARS, gt=0, description="longest caption "
                                   "accepted, in characters (COCO's are under 300)")
    scoring_memory_bytes: int | None = Field(
        _LIMITS.memory_bytes, gt=0, description="address space a scoring job's process "
        "may use; a job over it ends failed, the worker goes on (empty: no limit)")
    scoring_timeout_seconds: float | None = Field(
        _LIMITS.timeout_seconds, gt=0, description="time a scoring job may take")
    scoring_max_attempts: int = Field(
        _LIMITS.max_attempts, ge=1, description="times a job is started when its worker "
        "dies each time (killed, out of the machine's memory) before it ends failed")
    spice: Literal["off", "on"] = Field(
        "off", description="also score SPICE (the official Java jar: needs Java and `capeval "
        "fetch spice` on every worker; minutes per submission once the references are "
        "parsed); off: the leaderboard shows – in its column")
    spice_memory: str | None = Field(
        None, description="Java heap of SPICE (default: $CAPEVAL_SPICE_MEMORY, else 8G); it "
        "counts against scoring_memory_bytes")
    database_pool_size: int = Field(20, ge=1, description="database connections the "
                                    "requests of one server process use at once")
    log_format: Literal["json", "text"] = Field("json", description="one JSON object per "
                                                "log line, or plain text")
    log_level: str = "INFO"
    migrate: bool = Field(True, description="upgrade the database schema at start-up")
    secure_cookies: bool = Field(False, description="mark the sign-in cookie Secure "
                                 "(set when the server is behind HTTPS)")

    @classmethod
    def settings_customise_sources(cls, settings_cls: type[BaseSettings],
                                   init_settings: PydanticBaseSettingsSource,
                                   env_settings: PydanticBaseSettingsSource,
                                   dotenv_settings: PydanticBaseSettingsSource,
                                   file_secret_settings: PydanticBaseSettingsSource):
        path = os.environ.get("CAPEVAL_SETTINGS_FILE")
        sources = [init_settings, env_settings]
        if path:
            if not Path(path).is_file():
                raise FileNotFoundError(f"CAPEVAL_SETTINGS_FILE={path}: no such file. Fix: "
                                        f"point it at a TOML settings file, or unset it")
            sources.append(TomlConfigSettingsSource(settings_cls, toml_file=path))
        return tuple(sources)

    @property
    def backend(self) -> Literal["sqlite", "postgresql"]:
        return "sqlite" if self.database_url.startswith("sqlite") else "postgresql"

    @property
    def needs_postgres_modules(self) -> bool:
        """Whether this server imports psycopg and procrastinate (`capeval[postgres]`)."""
        return self.backend == "postgresql" or self.queue_kind == "procrastinate"

    @property
    def queue_kind(self) -> Literal["in-process", "procrastinate"]:
        if self.queue != "auto":
            return self.queue
        return "in-process" if self.backend == "sqlite" else "procrastinate"


def load_settings(settings_file: str | Path | None = None, **overrides) -> Settings:
    """Settings from the environment (and `settings_file`, or $CAPEVAL_SETTINGS_FILE)."""
    if settings_file is not None:
        if not Path(settings_file).is_file():
            raise FileNotFoundError(f"{settings_file}: no such settings file. Fix: give the "
                                    f"path of a TOML file with settings such as "
                                    f"database_url = \"sqlite:///capeval-server.db\"")
        previous = os.environ.get("CAPEVAL_SETTINGS_FILE")
        os.environ["CAPEVAL_SETTINGS_FILE"] = str(settings_file)
        try:
            return Settings(**overrides)
        finally:
            if previous is None:
                del os.environ["CAPEVAL_SETTINGS_FILE"]
            else:
                os.environ["CAPEVAL_SETTINGS_FILE"] = previous
    return Settings(**overrides)
