"""API tokens: random, shown once, stored as their SHA-256.

A token carries 256 random bits, so a fast hash is as safe as a slow one (there is
nothing to guess by brute force) and lookups stay one indexed query.
"""

from __future__ import annotations

import hashlib
import secrets

from sqlalchemy import select
from sqlalchemy.orm import Session

from capeval.server.models import ApiToken, Role, Team

PREFIX = "cpe_"


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def issue_token(session: Session, role: Role, team: Team | None = None,
                label: str = "") -> tuple[str, ApiToken]:
    """Create a token; returns (the token, to show once; its row, added to `session`)."""
    role = Role(role)
    if (role is Role.TEAM) != (team is not None):
        raise ValueError("a team token needs its team; an admin token has none")
    token = PREFIX + secrets.token_urlsafe(32)
    row = ApiToken(role=role, team=team, token_hash=hash_token(token),
                   prefix=token[: len(PREFIX) + 6], label=label)
    session.add(row)
    return token, row


def lookup_token(session: Session, token: str) -> ApiToken | None:
    """The live (not revoked) row of `token`, or None."""
    row = session.scalar(select(ApiToken).where(ApiToken.token_hash == hash_token(token)))
    if row is None or row.revoked_at is not None:
        return None
    return row
