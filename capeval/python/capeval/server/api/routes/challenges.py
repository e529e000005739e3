"""Challenges, their splits and reference sets (names and sizes only), leaderboards."""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Hashable
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query, Request, Response
from sqlalchemy.orm import Session

from capeval.server import crud
from capeval.server.api.deps import SessionDep
from capeval.server.api.schemas import ChallengeOut, LeaderboardOut
from capeval.server.services.leaderboards import DEFAULT_SORT, METRIC_KEYS, leaderboard

router = APIRouter(tags=["challenges"])

Metric = Literal[METRIC_KEYS]  # type: ignore[valid-type]


@router.get("/challenges", response_model=list[ChallengeOut])
def list_challenges(session: SessionDep) -> list[ChallengeOut]:
    return [ChallengeOut.of(c) for c in crud.challenges(session)]


@router.get("/challenges/{slug}", response_model=ChallengeOut)
def get_challenge(slug: str, session: SessionDep) -> ChallengeOut:
    return ChallengeOut.of(crud.challenge_or_404(session, slug))


@router.get("/challenges/{slug}/splits/{split}/leaderboard", response_model=LeaderboardOut,
            responses={304: {"description": "unchanged since the ETag sent as If-None-Match"}})
async def get_leaderboard(
        slug: str, split: str, request: Request,
        reference_set: Annotated[str | None, Query(
            description="c5, c40, ... (default: the split's first)")] = None,
        sort: Annotated[Metric, Query(description="metric to rank by")] = DEFAULT_SORT,
        order: Literal["desc", "asc"] = "desc") -> Response:
    """The published submissions of a split, ranked (ties share a rank). Served from
    memory until a leaderboard changes; send the ETag back as If-None-Match to get a 304
    while it has not."""

    _, (etag, body) = await request.app.state.leaderboards.aget(
        *json_leaderboard(slug, split, reference_set, sort, order))
    headers = {"ETag": etag, "Cache-Control": "no-cache"}
    if etag in request.headers.get("if-none-match", ""):
        return Response(status_code=304, headers=headers)
    return Response(body, media_type="application/json", headers=headers)


def json_leaderboard(slug: str, split: str, reference_set: str | None, sort: str,
                     order: str) -> tuple[Hashable, Callable[[Session], tuple[str, bytes]]]:
    """The cache key of a JSON leaderboard and how to compute it: (ETag, body)."""

    def compute(session: Session) -> tuple[str, bytes]:
        challenge = crud.challenge_or_404(session, slug)
        the_split = crud.split_or_404(challenge, split)
        rs = crud.reference_set_or_404(the_split, reference_set)
        try:
            entries = leaderboard(session, the_split, rs, sort=sort,
                                  descending=order == "desc")
        except ValueError as error:
            raise HTTPException(422, str(error)) from None
        body = LeaderboardOut(challenge=slug, split=split, reference_set=rs.name, sort=sort,
                              entries=entries).model_dump_json().encode()
        return f'"{hashlib.blake2b(body, digest_size=12).hexdigest()}"', body

    return ("json", slug, split, reference_set, sort, order), compute
