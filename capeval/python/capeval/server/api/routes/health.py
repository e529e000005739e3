"""GET /api/health: is the server up and its database reachable; who am I."""

from __future__ import annotations

import os

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from sqlalchemy import text

from capeval.evaluation import __version__
from capeval.server.api.deps import PrincipalDep, SessionDep
from capeval.server.api.schemas import HealthOut, PrincipalOut

router = APIRouter(tags=["health"])


@router.get("/health", response_model=HealthOut,
            responses={503: {"description": "the database is unreachable"}})
def health(request: Request, session: SessionDep):
    """200 when the database answers; 503 (with the same body) when it does not."""
    try:
        session.execute(text("SELECT 1"))
        database = "ok"
    except Exception as error:  # any driver error means "not healthy", not a 500
        database = f"unreachable: {type(error).__name__}"
    body = HealthOut(status="ok" if database == "ok" else "degraded", database=database,
                     queue=request.app.state.settings.queue_kind, version=__version__,
                     process=os.getpid())
    return JSONResponse(body.model_dump(), status_code=200 if database == "ok" else 503)


@router.get("/me", response_model=PrincipalOut, tags=["teams"])
def me(principal: PrincipalDep) -> PrincipalOut:
    """Who the token (or sign-in cookie) belongs to."""
    return PrincipalOut(role=principal.role.value if principal.role else None,
                        team=principal.team_name, token_prefix=principal.token_prefix)
