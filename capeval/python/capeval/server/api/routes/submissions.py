"""Submissions: upload, status, scores, per-image results, publication."""

from __future__ import annotations

import csv
import io
import json
from typing import Annotated, Literal

import anyio
from fastapi import APIRouter, File, Form, HTTPException, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response, StreamingResponse

from capeval.evaluation import DISPLAY_NAMES
from capeval.server import crud
from capeval.server.api.deps import SessionDep, SignedInDep, TeamDep
from capeval.server.api.schemas import DescriptionIn, StatusOut, SubmissionOut, SubmissionsOut
from capeval.server.services import uploads
from capeval.server.services.leaderboards import (
    NotPublishable,
    publish,
    published_among,
    unpublish,
)
from capeval.server.services.status_watcher import StatusNow, status_of
from capeval.server.services.uploads import check_description

router = APIRouter(tags=["submissions"])

REFUSALS = {
    413: {"description": "the upload is larger than the server's limit"},
    422: {"description": "the file is not valid; `problems` lists every problem at once"},
    429: {"description": "the team has used its submissions for today or in total"},
}


def _out(session, sub) -> SubmissionOut:
    return _many(session, [sub])[0]


def _many(session, subs) -> list[SubmissionOut]:
    published = published_among(session, (s.id for s in subs))
    return [SubmissionOut.of(s, s.id in published) for s in subs]


@router.post("/challenges/{slug}/submissions", status_code=201, response_model=SubmissionsOut,
             responses=REFUSALS)
def upload(request: Request, slug: str, session: SessionDep, principal: TeamDep,
                 file: Annotated[UploadFile, File(description=(
                     "a COCO results JSON, or a zip of captions_<split>_<method>_results.json "
                     "files, one per split"))],
                 split: Annotated[str | None, Form(description=(
                     "the split of a JSON whose name does not say it"))] = None,
                 method_name: Annotated[str, Form(max_length=200)] = "",
                 description: Annotated[str, Form(max_length=5000)] = "",
                 paper_url: Annotated[str | None, Form(max_length=500)] = None) -> SubmissionsOut:
    """Upload results; they are validated at once and queued for scoring."""
    # A plain function, so FastAPI runs it in its thread pool: validation and the
    # database work must not block the event loop that serves the other requests.
    challenge = crud.challenge_or_404(session, slug)
    data = file.file.read(request.app.state.settings.max_upload_bytes + 1)
    subs = uploads.submit_and_enqueue(session, principal, challenge, file.filename, data,
                                      settings=request.app.state.settings,
                                      queue=request.app.state.queue, split=split or None,
                                      method_name=method_name, description=description,
                                      paper_url=paper_url or None)
    return SubmissionsOut(submissions=_many(session, subs))


@router.get("/submissions", response_model=SubmissionsOut)
def list_submissions(session: SessionDep, principal: SignedInDep,
                     challenge: str | None = None) -> SubmissionsOut:
    """The team's submissions, newest first (an admin sees every team's)."""
    subs = crud.team_submissions(session, principal, challenge)
    return SubmissionsOut(submissions=_many(session, subs))


@router.get("/submissions/{submission_id}", response_model=SubmissionOut)
def get_submission(submission_id: int, session: SessionDep,
                   principal: SignedInDep) -> SubmissionOut:
    return _out(session, crud.submission_or_404(session, principal, submission_id))


def _status_or_404(request: Request, principal, submission_id: int) -> StatusNow:
    with request.app.state.sessions() as session:
        found = status_of(session, submission_id)
    if found is None or not principal.may_see_team(found[0]):
        raise HTTPException(404, f"no submission {submission_id} of yours")
    return found[1]


@router.get("/submissions/{submission_id}/status", response_model=StatusOut)
def get_status(submission_id: int, request: Request, principal: SignedInDep) -> StatusOut:
    """The submission's status alone (one row read by its key): what a poller needs."""
    return StatusOut(**_status_or_404(request, principal, submission_id).as_json())


@router.get("/submissions/{submission_id}/events",
            responses={200: {"content": {"text/event-stream": {}}}})
async def status_events(submission_id: int, request: Request,
                        principal: SignedInDep) -> StreamingResponse:
    """Server-Sent Events: an `event: status` with the status JSON now and at each
    change, ending after scored or failed; a comment line every 15 s keeps it open.
    One open stream instead of a request every second (the page and `capeval submit
    --wait` use it)."""
    now = await anyio.to_thread.run_sync(_status_or_404, request, principal, submission_id)

    async def stream():
        async for status in request.app.state.status_watcher.changes(now):
            if status is None:
                yield ": still waiting\n\n"
            else:
                yield f"event: status\ndata: {json.dumps(status.as_json())}\n\n"

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache",
                                      "X-Accel-Buffering": "no"})


@router.patch("/submissions/{submission_id}", response_model=SubmissionOut)
def describe_submission(submission_id: int, body: DescriptionIn, session: SessionDep,
                        principal: TeamDep) -> SubmissionOut:
    """Change the method name, description or paper link shown on the leaderboard."""
    sub = crud.submission_or_404(session, principal, submission_id)
    changes = body.model_dump(exclude_unset=True)
    check_description(changes.get("method_name") or "", changes.get("description") or "",
                      changes.get("paper_url"))
    for key, value in changes.items():
        setattr(sub, key, "" if value is None and key != "paper_url" else value)
    session.commit()
    return _out(session, sub)


@router.get("/submissions/{submission_id}/per-image",
            responses={200: {"content": {"application/json": {}, "text/csv": {}}}})
def per_image(submission_id: int, session: SessionDep, principal: SignedInDep,
              reference_set: str | None = None,
              format: Literal["json", "csv"] = Query("json")) -> Response:
    """Per-image scores of a scored submission to a public split (private splits: 404)."""
    sub = crud.submission_or_404(session, principal, submission_id)
    name, records = crud.per_image_scores(sub, reference_set)
    stem = f"submission{sub.id}_{sub.split.name}_{name}_per_image"
    if format == "json":
        return JSONResponse(records, headers={
            "Content-Disposition": f'attachment; filename="{stem}.json"'})
    keys = [k for k in DISPLAY_NAMES if records and k in records[0]]
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(["image_id", *(DISPLAY_NAMES[k] for k in keys)])
    for record in records:
        writer.writerow([record["image_id"], *(repr(record[k]) for k in keys)])
    return Response(out.getvalue(), media_type="text/csv", headers={
        "Content-Disposition": f'attachment; filename="{stem}.csv"'})


@router.post("/submissions/{submission_id}/publication", response_model=SubmissionOut,
             responses={409: {"description": "the submission is not scored"}})
def publish_submission(submission_id: int, session: SessionDep,
                       principal: TeamDep) -> SubmissionOut:
    """Show this submission on its split's leaderboard (in place of the team's previous)."""
    sub = crud.submission_or_404(session, principal, submission_id)
    try:
        publish(session, sub)
    except NotPublishable as error:
        raise HTTPException(409, str(error)) from None
    session.commit()
    return _out(session, sub)


@router.delete("/submissions/{submission_id}/publication", response_model=SubmissionOut)
def unpublish_submission(submission_id: int, session: SessionDep,
                         principal: TeamDep) -> SubmissionOut:
    """Take this submission off the leaderboard."""
    sub = crud.submission_or_404(session, principal, submission_id)
    unpublish(session, sub)
    session.commit()
    return _out(session, sub)
