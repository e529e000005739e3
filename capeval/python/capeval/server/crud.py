"""Look-ups shared by the API and the pages, with the access rules in one place.

A submission is visible to its own team and to admins only; to anyone else it does not
exist (404, not 403, so ids of other teams' submissions reveal nothing).
"""

from __future__ import annotations

from fastapi import HTTPException
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from capeval.server.auth import Principal
from capeval.server.models import (
    Challenge,
    ReferenceSet,
    Split,
    Submission,
    unpack_json,
)


def challenges(session: Session) -> list[Challenge]:
    """Every challenge, oldest first, with its splits and their reference sets loaded."""
    return list(session.scalars(select(Challenge).order_by(Challenge.id).options(
        selectinload(Challenge.splits).selectinload(Split.reference_sets))))


def challenge_or_404(session: Session, slug: str) -> Challenge:
    challenge = session.scalar(select(Challenge).where(Challenge.slug == slug)
                               .options(selectinload(Challenge.splits)
                                        .selectinload(Split.reference_sets)))
    if challenge is None:
        raise HTTPException(404, f"no challenge {slug!r}")
    return challenge


def split_or_404(challenge: Challenge, name: str) -> Split:
    for split in challenge.splits:
        if split.name == name:
            return split
    raise HTTPException(404, f"challenge {challenge.slug} has no split {name!r} "
                             f"(splits: {', '.join(s.name for s in challenge.splits)})")


def reference_set_or_404(split: Split, name: str | None) -> ReferenceSet:
    """The split's reference set `name`, or its first one (c5) when `name` is None."""
    if not split.reference_sets:
        raise HTTPException(404, f"split {split.name} has no reference set yet")
    if name is None:
        return min(split.reference_sets, key=lambda rs: rs.id)
    for rs in split.reference_sets:
        if rs.name == name:
            return rs
    raise HTTPException(404, f"split {split.name} has no reference set {name!r} (sets: "
                             f"{', '.join(rs.name for rs in split.reference_sets)})")


def submission_or_404(session: Session, principal: Principal, submission_id: int) -> Submission:
    sub = session.get(Submission, submission_id)
    if sub is None or not principal.may_see_team(sub.team_id):
        raise HTTPException(404, f"no submission {submission_id} of yours")
    return sub


def team_submissions(session: Session, principal: Principal,
                     challenge: str | None = None) -> list[Submission]:
    """The caller's team's submissions (an admin's: everyone's), newest first."""
    query = select(Submission).order_by(Submission.id.desc())
    if not principal.is_admin:
        query = query.where(Submission.team_id == principal.team_id)
    if challenge is not None:
        query = query.join(Split).join(Challenge).where(Challenge.slug == challenge)
    return list(session.scalars(query))


def per_image_scores(sub: Submission, reference_set: str | None) -> tuple[str, list[dict]]:
    """(reference set name, [{"image_id": ..., metric: value}, ...]) of a scored
    submission to a public split; 404 otherwise (private splits have none stored)."""
    if not sub.split.public:
        raise HTTPException(404, f"split {sub.split.name} is private: per-image scores are "
                                 f"not published for it")
    scores = sorted(sub.scores, key=lambda s: s.reference_set_id)
    if reference_set is not None:
        scores = [s for s in scores if s.reference_set.name == reference_set]
    if not scores or scores[0].per_image is None:
        raise HTTPException(404, f"submission {sub.id} has no per-image scores"
                                 + (f" against {reference_set}" if reference_set else "")
                                 + f" (it is {sub.status})")
    score = scores[0]
    records = [{"image_id": int(i), **values}
               for i, values in unpack_json(score.per_image).items()]
    return score.reference_set.name, records
