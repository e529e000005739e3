"""Organisers' routes: rescoring. (Challenges, splits, teams and reference sets are made
with `capeval admin`, on the database directly.)"""

from __future__ import annotations

from fastapi import APIRouter, Request

from capeval.server import crud
from capeval.server.api.deps import AdminDep, SessionDep
from capeval.server.api.schemas import RescoreOut
from capeval.server.services.admin import requeue_for_rescoring

router = APIRouter(prefix="/admin", tags=["admin"])


@router.post("/challenges/{slug}/rescore", response_model=RescoreOut)
def rescore(slug: str, request: Request, session: SessionDep, principal: AdminDep,
            split: str | None = None) -> RescoreOut:
    """Score every scored or failed submission again (e.g. after a metric upgrade)."""
    challenge = crud.challenge_or_404(session, slug)
    the_split = crud.split_or_404(challenge, split) if split else None
    ids = requeue_for_rescoring(session, challenge, the_split)
    session.commit()
    for submission_id in ids:
        request.app.state.queue.enqueue(submission_id)
    return RescoreOut(queued=ids)
