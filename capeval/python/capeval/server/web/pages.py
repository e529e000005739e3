"""The web pages: challenges, leaderboards, sign-in, upload, a team's submissions.

Pages read the sign-in cookie (set by /signin from a team's API token); who is asking
and the CSRF check of every form that changes something are dependencies (web/deps.py).
Leaderboards sort on the server (links in the column headers), so they work without
JavaScript; the only script refreshes the status of unfinished submissions.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from typing import Annotated

from fastapi import APIRouter, Form, HTTPException, Request, UploadFile
from fastapi.responses import HTMLResponse, RedirectResponse
from markupsafe import Markup
from sqlalchemy.orm import Session

from capeval.server import crud
from capeval.server.api.deps import COOKIE, SessionDep, principal_for
from capeval.server.auth import ANONYMOUS, Principal
from capeval.server.services import uploads
from capeval.server.services.leaderboards import (
    DEFAULT_SORT,
    METRIC_KEYS,
    NotPublishable,
    leaderboard,
    publish,
    published_among,
    unpublish,
)
from capeval.server.services.submissions import SubmissionRefused
from capeval.server.services.uploads import check_description
from capeval.server.web.deps import (
    PagePrincipal,
    SignedInForm,
    SignedInPage,
    TeamForm,
    TeamPage,
    cheap_page_principal,
    render,
    render_fragment,
)

router = APIRouter(include_in_schema=False)


@router.get("/", response_class=HTMLResponse)
def index(request: Request, session: SessionDep, principal: PagePrincipal):
    return render(request, "index.html", principal, challenges=crud.challenges(session))


@router.get("/challenges/{slug}", response_class=HTMLResponse)
def challenge_page(slug: str, request: Request, session: SessionDep,
                   principal: PagePrincipal):
    return render(request, "challenge.html", principal,
                  challenge=crud.challenge_or_404(session, slug))


@router.get("/challenges/{slug}/leaderboard", response_class=HTMLResponse)
async def leaderboard_page(slug: str, request: Request, split: str | None = None,
                     reference_set: str | None = None, sort: str = DEFAULT_SORT,
                     order: str = "desc"):
    """The leaderboard, its table rendered once per change (the same for everyone) and
    kept in memory; a visitor without a sign-in cookie costs no database work."""
    sort = sort if sort in METRIC_KEYS else DEFAULT_SORT
    descending = order != "asc"
    _, (title, body) = await request.app.state.leaderboards.aget(
        *html_leaderboard(slug, split, reference_set, sort, descending))
    return render(request, "leaderboard.html", await cheap_page_principal(request),
                  title=title, body=body)


def html_leaderboard(slug: str, split: str | None, reference_set: str | None, sort: str,
                     descending: bool) -> tuple[Hashable, Callable[[Session], tuple]]:
    """The cache key of a leaderboard's table and how to render it: (title, table)."""

    def compute(session: Session) -> tuple[str, Markup]:
        challenge = crud.challenge_or_404(session, slug)
        if not challenge.splits:
            raise HTTPException(404, f"challenge {slug} has no splits yet")
        the_split = crud.split_or_404(challenge, split) if split else challenge.splits[0]
        rs = crud.reference_set_or_404(the_split, reference_set)
        entries = leaderboard(session, the_split, rs, sort=sort, descending=descending)
        body = render_fragment("leaderboard_body.html", challenge=challenge, split=the_split,
                               reference_set=rs, entries=entries, sort=sort,
                               descending=descending)
        return challenge.title, Markup(body)

    return ("html", slug, split, reference_set, sort, descending), compute


@router.get("/signin", response_class=HTMLResponse)
def signin_page(request: Request, principal: PagePrincipal, next: str = "/submissions"):
    return render(request, "signin.html", principal, next=_safe(next))


@router.post("/signin")
def signin(request: Request, session: SessionDep, token: Annotated[str, Form()],
           next: Annotated[str, Form()] = "/submissions"):
    principal = principal_for(session, token.strip())
    if principal is ANONYMOUS:
        return render(request, "signin.html", ANONYMOUS, status_code=401, next=_safe(next),
                      error="That token is not valid (wrong, or revoked). Paste the whole "
                            "token, starting with cpe_.")
    response = RedirectResponse(_safe(next), status_code=303)
    response.set_cookie(COOKIE, token.strip(), httponly=True, samesite="strict",
                        secure=request.app.state.settings.secure_cookies,
                        max_age=30 * 24 * 3600)
    return response


@router.post("/signout")
def signout(principal: SignedInForm):
    response = RedirectResponse("/", status_code=303)
    response.delete_cookie(COOKIE)
    return response


@router.get("/challenges/{slug}/submit", response_class=HTMLResponse)
def submit_page(slug: str, request: Request, session: SessionDep, principal: TeamPage):
    return render(request, "submit.html", principal,
                  challenge=crud.challenge_or_404(session, slug), problems=[], form={})


@router.post("/challenges/{slug}/submit", response_class=HTMLResponse)
def submit_form(slug: str, request: Request, session: SessionDep, principal: TeamForm,
                file: UploadFile, split: Annotated[str, Form()] = "",
                method_name: Annotated[str, Form()] = "",
                description: Annotated[str, Form()] = "",
                paper_url: Annotated[str, Form()] = ""):
    challenge = crud.challenge_or_404(session, slug)
    data = file.file.read(request.app.state.settings.max_upload_bytes + 1)  # in a worker thread
    form = {"split": split, "method_name": method_name, "description": description,
            "paper_url": paper_url}
    try:
        uploads.submit_and_enqueue(session, principal, challenge, file.filename, data,
                                   settings=request.app.state.settings,
                                   queue=request.app.state.queue, split=split or None,
                                   method_name=method_name, description=description,
                                   paper_url=paper_url or None)
    except SubmissionRefused as refusal:
        return render(request, "submit.html", principal, status_code=refusal.status,
                      challenge=challenge, problems=refusal.problems, form=form)
    return RedirectResponse("/submissions", status_code=303)


@router.get("/submissions", response_class=HTMLResponse)
def submissions_page(request: Request, session: SessionDep, principal: SignedInPage):
    subs = crud.team_submissions(session, principal)
    published = set() if principal.is_admin else published_among(session, (s.id for s in subs))
    return render(request, "submissions.html", principal, submissions=subs,
                  published=published)


@router.get("/submissions/{submission_id}", response_class=HTMLResponse)
def submission_page(submission_id: int, request: Request, session: SessionDep,
                    principal: SignedInPage):
    return _submission(request, session, principal,
                       crud.submission_or_404(session, principal, submission_id))


def _submission(request: Request, session, principal: Principal, sub, status_code: int = 200,
                problems: list[str] = ()) -> HTMLResponse:
    return render(request, "submission.html", principal, status_code=status_code, sub=sub,
                  scores=sorted(sub.scores, key=lambda s: s.reference_set_id),
                  published=bool(published_among(session, [sub.id])),
                  problems=list(problems))


@router.post("/submissions/{submission_id}/publish")
def publish_form(submission_id: int, request: Request, session: SessionDep,
                 principal: TeamForm, method_name: Annotated[str, Form()] = "",
                 description: Annotated[str, Form()] = "",
                 paper_url: Annotated[str, Form()] = "",
                 action: Annotated[str, Form()] = "publish"):
    sub = crud.submission_or_404(session, principal, submission_id)
    try:
        if action == "unpublish":
            unpublish(session, sub)
        else:
            check_description(method_name, description, paper_url or None)
            sub.method_name, sub.description = method_name, description
            sub.paper_url = paper_url or None
            publish(session, sub)
        session.commit()
    except (SubmissionRefused, NotPublishable) as error:
        session.rollback()
        problems = getattr(error, "problems", [str(error)])
        return _submission(request, session, principal, sub, status_code=422,
                           problems=problems)
    return RedirectResponse(f"/submissions/{sub.id}", status_code=303)


def _safe(target: str) -> str:
    """Only redirect within this site (no //evil.example)."""
    return target if target.startswith("/") and not target.startswith("//") else "/submissions"
