"""Request dependencies: the database session and who is asking.

A client proves who it is with its API token, either as ``Authorization: Bearer
<token>`` (the API and `capeval submit`) or in the sign-in cookie the web pages set. The
cookie is accepted only for reads (GET) on the API, so a page of another site cannot
make a signed-in browser change anything through it; the web forms carry their own
CSRF token instead (see `csrf_token`). An annotator is known by the invitation cookie
that /annotate/start sets; their page sends its CSRF token with every save.
"""

from __future__ import annotations

import hashlib
import hmac
from collections.abc import AsyncIterator, Iterator
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request
from sqlalchemy.orm import Session

from capeval.server.auth import ANONYMOUS, Principal
from capeval.server.models import Annotator, Role
from capeval.server.services import campaigns
from capeval.server.tokens import lookup_token

COOKIE = "capeval_token"
ANNOTATOR_COOKIE = "capeval_annotator"


async def session_slot(request: Request) -> AsyncIterator[None]:
    """Wait for one of the database pool's connections before opening a session; the
    waiting is done in the event loop, holding no worker thread.

    Without it, more concurrent requests than the pool has connections deadlock: every
    worker thread of the thread pool (anyio's 40) waits in the database pool for a
    connection, while the requests holding the connections wait for a worker thread to
    validate their response model (which FastAPI does on the thread pool for a sync
    endpoint, before the session is closed). The load test found it (benches/)."""
    async with request.app.state.session_slots:
        yield


def get_session(request: Request,
                _slot: Annotated[None, Depends(session_slot)]) -> Iterator[Session]:
    with request.app.state.sessions() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]


def bearer_token(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    return None


def principal_for(session: Session, token: str | None) -> Principal:
    if not token:
        return ANONYMOUS
    row = lookup_token(session, token)
    if row is None:
        return ANONYMOUS
    return Principal(role=row.role, team_id=row.team_id,
                     team_name=row.team.name if row.team else None, token_prefix=row.prefix)


def current_principal(request: Request, session: SessionDep) -> Principal:
    """The caller; raises 401 for a token that is wrong or revoked (never silently
    anonymous, so a client with a typo hears about it)."""
    token = bearer_token(request)
    if token is None and request.method in ("GET", "HEAD"):
        token = request.cookies.get(COOKIE)
    principal = principal_for(session, token)
    if token and principal is ANONYMOUS:
        raise HTTPException(401, "this API token is not valid (wrong, or revoked). Fix: "
                                 "ask the organisers for a new one",
                            headers={"WWW-Authenticate": "Bearer"})
    request.state.principal = principal
    return principal


PrincipalDep = Annotated[Principal, Depends(current_principal)]


def require_team(principal: PrincipalDep) -> Principal:
    if principal.role is not Role.TEAM:
        raise HTTPException(401 if principal.role is None else 403,
                            "this needs a team's API token (Authorization: Bearer <token>)",
                            headers={"WWW-Authenticate": "Bearer"})
    return principal


def require_signed_in(principal: PrincipalDep) -> Principal:
    if principal.role is None:
        raise HTTPException(401, "this needs an API token (Authorization: Bearer <token>)",
                            headers={"WWW-Authenticate": "Bearer"})
    return principal


def require_admin(principal: PrincipalDep) -> Principal:
    if not principal.is_admin:
        raise HTTPException(401 if principal.role is None else 403,
                            "this needs an admin token", headers={"WWW-Authenticate": "Bearer"})
    return principal


TeamDep = Annotated[Principal, Depends(require_team)]
SignedInDep = Annotated[Principal, Depends(require_signed_in)]
AdminDep = Annotated[Principal, Depends(require_admin)]


def csrf_token(cookie_token: str) -> str:
    """The form token of a signed-in browser: derived from its sign-in token, so another
    site (which cannot read the cookie) cannot forge it."""
    return hmac.new(cookie_token.encode(), b"capeval-csrf", hashlib.sha256).hexdigest()


def csrf_matches(cookie_token: str | None, submitted: str | None) -> bool:
    return bool(cookie_token and submitted
                and hmac.compare_digest(csrf_token(cookie_token), submitted))



def current_annotator(request: Request, session: SessionDep) -> Annotator | None:
    """The annotator of the invitation cookie, or None (none, or a withdrawn one)."""
    token = request.cookies.get(ANNOTATOR_COOKIE)
    return campaigns.annotator_for(session, token) if token else None


AnnotatorDep = Annotated[Annotator | None, Depends(current_annotator)]


def annotator_writing(request: Request, annotator: AnnotatorDep,
                      x_csrf_token: Annotated[str | None, Header(
                          description="the annotation page's CSRF token")] = None
                      ) -> Annotator:
    """The annotator of a save, which must carry the CSRF token of their page."""
    if annotator is None:
        raise HTTPException(401, "open your invitation link again")
    if not csrf_matches(request.cookies.get(ANNOTATOR_COOKIE), x_csrf_token):
        raise HTTPException(403, "the page is out of date: reload it (your text is kept)")
    return annotator


WritingAnnotatorDep = Annotated[Annotator, Depends(annotator_writing)]
