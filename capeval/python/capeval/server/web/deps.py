"""What the pages share: the templates, who is asking (as dependencies, like the API's in
`api/deps.py`) and the checks of the forms that change something.

Pages read the sign-in cookie and serve a wrong or revoked one as anonymous (a page never
fails on a stale cookie). A page for signed-in visitors raises `SignInFirst`, which
main.py answers with a redirect to /signin and back. Every form that changes something
carries a CSRF token derived from the cookie and is refused without it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import anyio
from fastapi import Depends, Form, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates

from capeval.evaluation import DISPLAY_NAMES, __version__
from capeval.server.api.deps import COOKIE, SessionDep, csrf_matches, csrf_token, principal_for
from capeval.server.auth import ANONYMOUS, Principal
from capeval.server.models import Role, Status
from capeval.server.services.leaderboards import METRIC_KEYS

templates = Jinja2Templates(directory=Path(__file__).resolve().parent / "templates")
templates.env.globals.update(DISPLAY_NAMES=DISPLAY_NAMES, METRIC_KEYS=METRIC_KEYS,
                             version=__version__)
FINISHED = (Status.SCORED, Status.FAILED)


class SignInFirst(Exception):
    """A page for signed-in visitors (or for teams only) asked for by someone else."""


def signin_redirect(request: Request, error: SignInFirst | None = None) -> RedirectResponse:
    """To /signin, and back to this page afterwards (main.py's handler of SignInFirst)."""
    return RedirectResponse(f"/signin?next={request.url.path}", status_code=303)


def page_principal(request: Request, session: SessionDep) -> Principal:
    principal = principal_for(session, request.cookies.get(COOKIE))
    request.state.principal = principal  # for the request log and the error pages
    return principal


PagePrincipal = Annotated[Principal, Depends(page_principal)]


async def cheap_page_principal(request: Request) -> Principal:
    """Who is asking, for a page that needs no session of its own (a cached leaderboard):
    anonymous visitors, the crowd of a deadline, cost no database work; a signed-in one
    one token look-up, in a worker thread."""
    token = request.cookies.get(COOKIE)
    principal = ANONYMOUS
    if token:
        def look_up() -> Principal:
            with request.app.state.sessions() as session:
                return principal_for(session, token)

        principal = await anyio.to_thread.run_sync(look_up)
    request.state.principal = principal
    return principal


def signed_in(principal: PagePrincipal) -> Principal:
    if principal.role is None:
        raise SignInFirst
    return principal


def team_signed_in(principal: PagePrincipal) -> Principal:
    if principal.role is not Role.TEAM:
        raise SignInFirst
    return principal


SignedInPage = Annotated[Principal, Depends(signed_in)]
TeamPage = Annotated[Principal, Depends(team_signed_in)]


def _form_checker(team_only: bool):
    def check_form(request: Request, principal: PagePrincipal,
                   csrf: Annotated[str, Form()] = "") -> Principal:
        if principal.role is None:
            raise HTTPException(401, "sign in first")
        if team_only and principal.role is not Role.TEAM:
            raise HTTPException(403, "only a team can do this")
        if not csrf_matches(request.cookies.get(COOKIE), csrf):
            raise HTTPException(403, "the form is out of date (CSRF check failed): reload "
                                     "the page and try again")
        return principal
    return check_form


# The sender of a form with a valid CSRF token (its `csrf` field): signed in, or a team.
SignedInForm = Annotated[Principal, Depends(_form_checker(team_only=False))]
TeamForm = Annotated[Principal, Depends(_form_checker(team_only=True))]


def render(request: Request, name: str, principal: Principal, status_code: int = 200,
           **context) -> HTMLResponse:
    """A page of base.html, which needs who is signed in and the sign-out form's token."""
    token = request.cookies.get(COOKIE)
    return templates.TemplateResponse(
        request, name, {"principal": principal, "csrf": csrf_token(token) if token else "",
                        "finished": FINISHED, **context}, status_code=status_code)


def render_fragment(name: str, **context) -> str:
    """A template that is not a page (no visitor in it), as a string."""
    return templates.get_template(name).render(DISPLAY_NAMES=DISPLAY_NAMES,
                                                METRIC_KEYS=METRIC_KEYS, **context)


def page_error(request: Request, status_code: int, detail: str) -> Response:
    principal = getattr(request.state, "principal", ANONYMOUS)
    return render(request, "error.html", principal, status_code=status_code,
                  code=status_code, detail=detail)
