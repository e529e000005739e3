"""Challenges, their splits and reference sets (names and sizes only), leaderboards."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Query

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


@router.get("/challenges/{slug}/splits/{split}/leaderboard", response_model=LeaderboardOut)
def get_leaderboard(
        slug: str, split: str, session: SessionDep,
        reference_set: Annotated[str | None, Query(
            description="c5, c40, ... (default: the split's first)")] = None,
        sort: Annotated[Metric, Query(description="metric to rank by")] = DEFAULT_SORT,
        order: Literal["desc", "asc"] = "desc") -> LeaderboardOut:
    """The published submissions of a split, ranked (ties share a rank)."""
    challenge = crud.challenge_or_404(session, slug)
    the_split = crud.split_or_404(challenge, split)
    rs = crud.reference_set_or_404(the_split, reference_set)
    try:
        entries = leaderboard(session, the_split, rs, sort=sort, descending=order == "desc")
    except ValueError as error:
        raise HTTPException(422, str(error)) from None
    return LeaderboardOut(challenge=slug, split=split, reference_set=rs.name, sort=sort,
                          entries=entries)
