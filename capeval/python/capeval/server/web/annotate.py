"""The annotator's page and the organiser's campaign page.

An annotator opens their invitation link (/annotate/start?invitation=...), which sets
a cookie of its own (separate from a team's sign-in) and leads to /annotate: the next
image of the campaign, the instructions, a caption box, previous/next through what
they have captioned, and their progress. The page checks the rules it can in the
browser (static/annotate.js) and keeps what is typed in the browser's storage until the
server has it, so a reload or a lost connection loses nothing; the server checks again
(and what only it can: duplicates, leases) and says why it refuses (the save is an API
route: api/routes/campaigns.py). Organisers (an admin sign-in) see a campaign's
progress, annotators, caption lengths and flagged captions at /campaigns/{slug}, and
download its captions as a COCO file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, Request, UploadFile
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse, Response

from capeval.server.api.deps import ANNOTATOR_COOKIE, AnnotatorDep, SessionDep, csrf_token
from capeval.server.models import Campaign, CaptionSlot
from capeval.server.services import campaign_references, campaigns
from capeval.server.web.deps import PagePrincipal, SignedInForm, SignInFirst, render

router = APIRouter(include_in_schema=False)


@router.get("/annotate/start")
def start(invitation: str, request: Request, session: SessionDep):
    """The invitation link: remember the annotator in a cookie, then the page."""
    if campaigns.annotator_for(session, invitation.strip()) is None:
        raise HTTPException(401, "this invitation is not valid (mistyped, or withdrawn): "
                                 "ask the organisers for a new link")
    response = RedirectResponse("/annotate", status_code=303)
    # lax, not strict: the link arrives from another site (an e-mail), and a strict
    # cookie would not come back on the redirect; writes need the page's CSRF token.
    response.set_cookie(ANNOTATOR_COOKIE, invitation.strip(), httponly=True, samesite="lax",
                        secure=request.app.state.settings.secure_cookies,
                        max_age=60 * 24 * 3600)
    return response


@router.get("/annotate", response_class=HTMLResponse)
def annotate_page(request: Request, session: SessionDep, annotator: AnnotatorDep,
                  principal: PagePrincipal, slot: int | None = None):
    """The next image to caption (or `slot`, one of the annotator's); the page's script
    saves through the API (POST /api/annotate/captions)."""
    if annotator is None:
        return render(request, "annotate.html", principal, annotator=None)
    mine = campaigns.history(session, annotator)
    shown = next((s for s in mine if s.id == slot), None) if slot is not None else None
    if slot is not None and shown is None:
        raise HTTPException(404, f"image slot {slot} is not one of yours")
    if shown is None:
        shown = campaigns.claim(session, annotator)
        session.commit()
        mine = campaigns.history(session, annotator)
    progress = campaigns.counts(session, annotator.campaign)
    written = sum(s.caption is not None for s in mine)
    index = next((i for i, s in enumerate(mine) if shown is not None and s.id == shown.id),
                 len(mine))
    previous = mine[index - 1] if index > 0 else None
    following = mine[index + 1] if index + 1 < len(mine) else None
    return render(request, "annotate.html", principal, annotator=annotator,
                  campaign=annotator.campaign, slot=shown, previous=previous,
                  following=following, written=written, progress=progress,
                  csrf_annotator=csrf_token(request.cookies[ANNOTATOR_COOKIE]))


@router.get("/annotate/images/{slot_id}")
def image(slot_id: int, session: SessionDep, annotator: AnnotatorDep):
    slot = session.get(CaptionSlot, slot_id)
    if annotator is None or slot is None or slot.annotator_id != annotator.id:
        raise HTTPException(404, "no such image for you")
    picture = slot.image
    if picture.path is not None:
        if not Path(picture.path).is_file():
            raise HTTPException(404, f"{picture.file_name} is missing on the server")
        return FileResponse(picture.path, media_type=picture.content_type)
    if picture.data is None:
        raise HTTPException(404, f"{picture.file_name} was imported without its image")
    return Response(picture.data, media_type=picture.content_type,
                    headers={"cache-control": "private, max-age=3600"})


def organisers_campaign(slug: str, session: SessionDep, principal: PagePrincipal) -> Campaign:
    if principal.role is None:
        raise SignInFirst
    if not principal.is_admin:
        raise HTTPException(403, "campaigns are for the organisers (an admin sign-in)")
    try:
        return campaigns.get_campaign(session, slug)
    except campaigns.CampaignError as error:
        raise HTTPException(404, str(error)) from None


OrganisersCampaign = Annotated[Campaign, Depends(organisers_campaign)]


@router.get("/campaigns/{slug}", response_class=HTMLResponse)
def campaign_page(request: Request, session: SessionDep, campaign: OrganisersCampaign,
                  principal: PagePrincipal):
    """Progress (kept current by static/campaign.js polling the API), annotators,
    caption lengths, flagged captions; the image upload and the export."""
    return _campaign(request, session, principal, campaign)


def _campaign(request: Request, session, principal, campaign, status_code: int = 200,
              problems: list[str] = (), notice: str = "") -> HTMLResponse:
    progress = campaigns.progress(session, campaign)
    return render(request, "campaign.html", principal, status_code=status_code,
                  campaign=campaign, progress=progress,
                  histogram=_histogram(progress.lengths), problems=list(problems),
                  notice=notice)


@router.post("/campaigns/{slug}/images", response_class=HTMLResponse)
def upload_images(request: Request, session: SessionDep, campaign: OrganisersCampaign,
                  principal: SignedInForm, files: list[UploadFile]):
    """The organiser's upload: every file is an image of the campaign, or none is."""
    try:
        added = campaigns.add_images(session, campaign, [
            campaigns.NewImage(f.filename or "unnamed", data=f.file.read()) for f in files])
        session.commit()
    except campaigns.CampaignError as error:
        session.rollback()
        return _campaign(request, session, principal, campaign, status_code=422,
                         problems=[f"{error} (nothing was added)"])
    return _campaign(request, session, principal, campaign,
                     notice=f"added {len(added)} image{'s' if len(added) != 1 else ''}")


@router.get("/campaigns/{slug}/captions.json")
def export(slug: str, session: SessionDep, campaign: OrganisersCampaign):
    """The campaign's captions as a COCO file. A download of the page, not an API route:
    they may be a private split's references, which no API response carries."""
    return JSONResponse(campaign_references.export_annotations(session, campaign), headers={
        "content-disposition": f'attachment; filename="captions_{slug}.json"'})


def _histogram(lengths) -> dict:
    """Bars of an inline SVG: words per caption -> count."""
    if not lengths:
        return {"bars": [], "width": 0, "height": 0}
    low, high, top = min(lengths), max(lengths), max(lengths.values())
    width, height, bar = 24, 120, 20
    bars = [{"x": (k - low) * width, "h": round(height * lengths.get(k, 0) / top),
             "words": k, "count": lengths.get(k, 0)} for k in range(low, high + 1)]
    return {"bars": bars, "width": (high - low + 1) * width, "height": height, "bar": bar}
