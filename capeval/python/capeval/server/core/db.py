"""Database engines, sessions and migrations.

SQLite (a file, the embedded default) and PostgreSQL (by URL) are both first-class. The
schema is only ever created by the Alembic migrations (`migrate`), never by
`create_all`, so a database made here is the same as one upgraded from any release.
PostgreSQL's driver and task queue come with the `capeval[postgres]` extra and are only
imported for a PostgreSQL URL: a SQLite server never needs them.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import Engine, create_engine, event
from sqlalchemy.orm import Session, sessionmaker

MIGRATIONS = Path(__file__).resolve().parents[1] / "alembic"
#: What the PostgreSQL back-end imports beyond the server extra (its driver, its queue).
POSTGRES_MODULES = ("psycopg", "procrastinate")


def require_postgres_modules() -> None:
    """Raise ModuleNotFoundError naming `capeval[postgres]` unless PostgreSQL's driver and
    queue are installed: better at start-up than as a traceback from deep inside."""
    for name in POSTGRES_MODULES:
        if importlib.util.find_spec(name) is None:
            raise ModuleNotFoundError(f"the PostgreSQL back-end needs {name}, which is not "
                                      f"installed: pip install 'capeval[postgres]'", name=name)


def make_engine(url: str, **kwargs) -> Engine:
    """An engine for `url`; SQLite gets foreign keys enforced and write-ahead logging (so
    readers do not block the scoring worker's writes)."""
    engine = create_engine(url, **kwargs)
    if engine.dialect.name == "sqlite":
        @event.listens_for(engine, "connect")
        def _sqlite_pragmas(dbapi_connection, _record):
            cursor = dbapi_connection.cursor()
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA journal_mode=WAL")
            cursor.execute("PRAGMA busy_timeout=5000")
            cursor.close()
    return engine


def session_factory(engine: Engine) -> sessionmaker[Session]:
    return sessionmaker(engine, expire_on_commit=False)


def ours(name: str | None, type_: str, parent_names: dict) -> bool:
    """Alembic's `include_name` filter: the task queue's tables (procrastinate_*) share
    the database but are procrastinate's to migrate, not ours."""
    table = name if type_ == "table" else parent_names.get("table_name")
    return not (table or "").startswith("procrastinate_")


def alembic_config(url: str) -> Config:
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return config


def migrate(url: str, revision: str = "head") -> None:
    """Upgrade the database at `url` to `revision` (creates it from nothing)."""
    command.upgrade(alembic_config(url), revision)
