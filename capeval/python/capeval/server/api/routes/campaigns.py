"""Caption campaigns: an annotator's saves (from their page's script) and a campaign's
progress (polled by the organisers' campaign page).

The campaign's captions themselves are no API response (they may be a private split's
references): organisers download them from the campaign page, or with `capeval admin
campaign export`.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException
from fastapi.responses import JSONResponse

from capeval.server.api.deps import AdminDep, SessionDep, WritingAnnotatorDep
from capeval.server.api.schemas import (
    CampaignProgressOut,
    CaptionIn,
    CaptionProblemOut,
    CaptionRefusedOut,
    CaptionSavedOut,
)
from capeval.server.models import Campaign
from capeval.server.services import campaigns

router = APIRouter(tags=["campaigns"])


@router.post("/annotate/captions", response_model=CaptionSavedOut, responses={
    401: {"description": "no invitation cookie (open the invitation link again)"},
    403: {"description": "the page's CSRF token (X-CSRF-Token) is missing or out of date"},
    404: {"description": "the slot is not in the annotator's campaign"},
    422: {"model": CaptionRefusedOut,
          "description": "the caption breaks the campaign's rules, or the slot went to "
                         "another annotator (lease); `problems` says which"}})
def save_caption(body: CaptionIn, session: SessionDep,
                 annotator: WritingAnnotatorDep) -> CaptionSavedOut | JSONResponse:
    """Store (or correct) the annotator's caption of one of their images."""
    try:
        campaigns.save_caption(session, annotator, body.slot_id, body.caption)
        session.commit()
    except campaigns.CaptionRefused as refusal:
        session.rollback()
        refused = CaptionRefusedOut(problems=[
            CaptionProblemOut(rule=p.rule, message=p.message) for p in refusal.problems])
        return JSONResponse(refused.model_dump(), status_code=422)
    except campaigns.CampaignError as error:
        session.rollback()
        raise HTTPException(404, str(error)) from None
    mine = [s.id for s in campaigns.history(session, annotator)]
    later = mine[mine.index(body.slot_id) + 1:] if body.slot_id in mine else []
    return CaptionSavedOut(saved=True,
                           next=f"/annotate?slot={later[0]}" if later else "/annotate")


def organisers_campaign(slug: str, session: SessionDep, principal: AdminDep) -> Campaign:
    try:
        return campaigns.get_campaign(session, slug)
    except campaigns.CampaignError as error:
        raise HTTPException(404, str(error)) from None


@router.get("/campaigns/{slug}/progress", response_model=CampaignProgressOut)
def progress(session: SessionDep,
             campaign: Annotated[Campaign, Depends(organisers_campaign)]
             ) -> CampaignProgressOut:
    """How far the campaign is (an admin's token, or the sign-in cookie of one)."""
    p = campaigns.counts(session, campaign)
    return CampaignProgressOut(captions=p.captions, slots=p.slots, images=p.images,
                               complete_images=p.complete_images, fraction=p.fraction)
