"""The server's schema: migrations, the submission lifecycle, tokens (SQLite and
PostgreSQL, see the `database_url` fixture)."""

from __future__ import annotations

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.migration import MigrationContext
from sqlalchemy import inspect, text
from sqlalchemy.exc import IntegrityError

from capeval.server.core.db import (
    alembic_config,
    make_engine,
    migrate,
    ours,
    session_factory,
)
from capeval.server.models import (
    Base,
    Challenge,
    LifecycleError,
    Role,
    Split,
    Status,
    Submission,
    Team,
    pack_json,
    unpack_json,
    utcnow,
)
from capeval.server.tokens import hash_token, issue_token, lookup_token


@pytest.fixture
def db(database_url):
    url = database_url
    engine = make_engine(url)
    yield url, engine, session_factory(engine)
    engine.dispose()


def test_migrations_build_exactly_the_schema_of_the_models(db):
    url, engine, _ = db
    with engine.connect() as connection:
        context = MigrationContext.configure(connection, opts={"include_name": ours})
        diff = compare_metadata(context, Base.metadata)
    assert diff == [], diff
    assert set(inspect(engine).get_table_names()) >= {
        "challenges", "splits", "reference_sets", "teams", "members", "api_tokens",
        "submissions", "scores", "publications", "campaigns", "campaign_images",
        "annotators", "caption_slots", "alembic_version"}
    command.downgrade(alembic_config(url), "base")
    left = [t for t in inspect(make_engine(url)).get_table_names() if ours(t, "table", {})]
    assert left == ["alembic_version"]
    migrate(url)  # and up again


def _submission(session):
    challenge = Challenge(slug="coco", title="COCO captions")
    split = Split(challenge=challenge, name="val2014", public=True)
    team = Team(name="team a")
    sub = Submission(team=team, split=split, filename="r.json", results=pack_json([]))
    session.add(sub)
    session.commit()
    return sub


def test_submission_lifecycle(db):
    _, _, sessions = db
    with sessions() as session:
        sub = _submission(session)
        assert sub.status is Status.RECEIVED
        for status in ("validated", "queued", "scoring", "queued", "scoring", "scored"):
            sub.advance(status)  # scoring -> queued: a retried job
        with pytest.raises(LifecycleError, match="from scored to scoring"):
            sub.advance(Status.SCORING)
        sub.advance(Status.QUEUED)  # rescoring
        with pytest.raises(LifecycleError, match="needs a reason"):
            sub.advance(Status.FAILED)
        sub.advance(Status.FAILED, "image 42 has no caption")
        session.commit()
        assert sub.reason == "image 42 has no caption"
        sub.advance(Status.QUEUED)
        assert sub.reason is None
        session.commit()
    with sessions() as session:
        stored = session.get(Submission, sub.id)
        assert stored.status is Status.QUEUED
        assert unpack_json(stored.results) == []


def test_statuses_outside_the_lifecycle_are_refused_by_the_database(db):
    _, engine, sessions = db
    with sessions() as session:
        sub = _submission(session)
        sub_id = sub.id
    with engine.connect() as connection, pytest.raises(IntegrityError):
        connection.execute(text("UPDATE submissions SET status = 'lost' WHERE id = :i"),
                           {"i": sub_id})
        connection.commit()


def test_tokens_are_stored_hashed_and_can_be_revoked(db):
    _, _, sessions = db
    with sessions() as session:
        team = Team(name="team b")
        token, row = issue_token(session, Role.TEAM, team, label="laptop")
        admin_token, _ = issue_token(session, Role.ADMIN)
        session.commit()
        assert token.startswith("cpe_") and len(token) > 40
        assert row.token_hash == hash_token(token) != token
        assert token not in row.prefix + row.label and row.prefix == token[:10]
        found = lookup_token(session, token)
        assert found is not None and found.team.name == "team b" and found.role is Role.TEAM
        assert lookup_token(session, admin_token).role is Role.ADMIN
        assert lookup_token(session, token + "x") is None
        row.revoked_at = utcnow()
        session.commit()
        assert lookup_token(session, token) is None
        with pytest.raises(ValueError, match="needs its team"):
            issue_token(session, Role.TEAM)
        with pytest.raises(ValueError, match="needs its team"):
            issue_token(session, Role.ADMIN, team)


def test_sqlite_enforces_foreign_keys(db):
    _, _, sessions = db
    with sessions() as session:
        session.add(Split(challenge_id=999, name="val2014"))
        with pytest.raises(IntegrityError):
            session.commit()


def test_packed_json_round_trips_unicode():
    value = {"1": ["Ein Hund läuft ｜ über die Wiese", "a 🐕"], "2": []}
    blob = pack_json(value)
    assert unpack_json(blob) == value
    assert pack_json(value) == blob  # deterministic (no gzip timestamp)
