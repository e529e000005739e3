"""What organisers do: challenges, splits, teams, tokens, reference sets, rescoring.

Used by `capeval admin ...` (directly on the database, like a management command) and
by the demo set-up of `capeval serve`. Each function adds to the session it is given;
the caller commits.
"""

from __future__ import annotations

import os
import re

from sqlalchemy import select
from sqlalchemy.orm import Session

from capeval import io
from capeval.server.models import (
    ApiToken,
    Challenge,
    Member,
    ReferenceSet,
    Role,
    Split,
    Status,
    Submission,
    Team,
    utcnow,
)
from capeval.server.services.references import add_reference_set
from capeval.server.tokens import issue_token

SLUG = re.compile(r"^[a-z0-9][a-z0-9-]{0,63}$")


class AdminError(ValueError):
    """An organiser's request that cannot be done as asked (the message says why)."""


def create_challenge(session: Session, slug: str, title: str, description: str = "") -> Challenge:
    if not SLUG.match(slug):
        raise AdminError(f"challenge slug {slug!r}: use lower-case letters, digits and "
                         f"dashes, e.g. coco-captions")
    if session.scalar(select(Challenge).where(Challenge.slug == slug)):
        raise AdminError(f"challenge {slug} exists already")
    challenge = Challenge(slug=slug, title=title, description=description)
    session.add(challenge)
    return challenge


def get_challenge(session: Session, slug: str) -> Challenge:
    challenge = session.scalar(select(Challenge).where(Challenge.slug == slug))
    if challenge is None:
        known = ", ".join(session.scalars(select(Challenge.slug))) or "none yet"
        raise AdminError(f"no challenge {slug!r} (challenges: {known})")
    return challenge


def add_split(session: Session, challenge: Challenge, name: str, *, public: bool,
              daily_limit: int | None = 1, total_limit: int | None = 5) -> Split:
    if not re.fullmatch(r"[A-Za-z0-9]+", name):
        raise AdminError(f"split name {name!r}: letters and digits only, as COCO names "
                         f"them (val2014, test2014)")
    if any(s.name == name for s in challenge.splits):
        raise AdminError(f"challenge {challenge.slug} has a split {name} already")
    for limit in (daily_limit, total_limit):
        if limit is not None and limit < 1:
            raise AdminError("limits are at least 1 (or none: unlimited)")
    split = Split(challenge=challenge, name=name, public=public, daily_limit=daily_limit,
                  total_limit=total_limit)
    session.add(split)
    return split


def get_split(session: Session, challenge: Challenge, name: str) -> Split:
    for split in challenge.splits:
        if split.name == name:
            return split
    known = ", ".join(s.name for s in challenge.splits) or "none yet"
    raise AdminError(f"challenge {challenge.slug} has no split {name!r} (splits: {known})")


def load_reference_set(session: Session, split: Split, name: str,
                       annotations: str | os.PathLike[str] | bytes) -> ReferenceSet:
    """Load a COCO caption annotation file as the split's reference set `name`."""
    if session.scalar(select(ReferenceSet).where(ReferenceSet.split_id == split.id,
                                                 ReferenceSet.name == name)):
        raise AdminError(f"split {split.name} has a reference set {name} already")
    return add_reference_set(session, split, name, io.load_references(annotations))


def create_team(session: Session, name: str,
                members: list[tuple[str, str]] = ()) -> Team:
    """A team with (name, email) members."""
    if not name.strip():
        raise AdminError("a team needs a name")
    if session.scalar(select(Team).where(Team.name == name)):
        raise AdminError(f"team {name!r} exists already")
    team = Team(name=name, members=[Member(name=n, email=e) for n, e in members])
    session.add(team)
    return team


def get_team(session: Session, name: str) -> Team:
    team = session.scalar(select(Team).where(Team.name == name))
    if team is None:
        raise AdminError(f"no team {name!r}")
    return team


def issue(session: Session, *, team: Team | None = None, admin: bool = False,
          label: str = "") -> str:
    """A new token for `team` (or an admin token); returns it, to be shown once."""
    if admin == (team is not None):
        raise AdminError("a token is either a team's or an admin's")
    token, _ = issue_token(session, Role.ADMIN if admin else Role.TEAM, team, label)
    return token


def revoke(session: Session, prefix: str) -> int:
    """Revoke the live tokens whose prefix is `prefix`; returns how many."""
    rows = session.scalars(select(ApiToken).where(ApiToken.prefix == prefix,
                                                  ApiToken.revoked_at.is_(None))).all()
    for row in rows:
        row.revoked_at = utcnow()
    return len(rows)


def requeue_for_rescoring(session: Session, challenge: Challenge,
                          split: Split | None = None) -> list[int]:
    """Queue every scored or failed submission of the challenge (or one split) again,
    e.g. after a metric upgrade; returns their ids (the caller enqueues them)."""
    query = (select(Submission).join(Split)
             .where(Split.challenge_id == challenge.id,
                    Submission.status.in_([Status.SCORED, Status.FAILED])))
    if split is not None:
        query = query.where(Submission.split_id == split.id)
    subs = session.scalars(query.order_by(Submission.id)).all()
    for sub in subs:
        sub.advance(Status.QUEUED)
    return [sub.id for sub in subs]
