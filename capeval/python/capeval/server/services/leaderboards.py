"""Publications and leaderboards.

A team shows at most one scored submission per split on the public leaderboard (its
publication); a leaderboard is the published submissions' corpus scores against one
reference set of the split (c5, c40, ...), ranked by one metric, with the reference
set's human baseline among them when it has one (the "Human" row).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from capeval.evaluation import DISPLAY_NAMES
from capeval.server.models import (
    Publication,
    ReferenceSet,
    Score,
    Split,
    Status,
    Submission,
    Team,
    utcnow,
)

#: Leaderboard columns, in the order of the COCO leaderboard; CIDEr-D ranks by default.
METRIC_KEYS = tuple(DISPLAY_NAMES)
DEFAULT_SORT = "CIDEr"


class NotPublishable(ValueError):
    """A submission that cannot be published (not scored yet, or failed)."""


@dataclass(frozen=True)
class Entry:
    rank: int
    team: str
    submission_id: int | None  # None for the human baseline
    method_name: str
    description: str
    paper_url: str | None
    published_at: datetime
    scores: dict[str, float]
    #: The reference set's human baseline (its held-out human captions), not a team's.
    baseline: bool = False
    #: The 95 % bootstrap interval of each score, [lower, upper] (none for the baseline
    #: and for scores from before intervals were kept).
    intervals: dict[str, list[float]] = dataclasses.field(default_factory=dict)


HUMAN = "Human"


def publish(session: Session, submission: Submission) -> Publication:
    """Show `submission` on its split's leaderboard in place of the team's previous one."""
    if submission.status is not Status.SCORED:
        raise NotPublishable(f"submission {submission.id} is {submission.status}; only a "
                             f"scored submission can be published")
    publication = session.scalar(select(Publication).where(
        Publication.team_id == submission.team_id, Publication.split_id == submission.split_id))
    if publication is None:
        publication = Publication(team_id=submission.team_id, split_id=submission.split_id,
                                  submission_id=submission.id)
        session.add(publication)
    else:
        publication.submission_id = submission.id
        publication.published_at = utcnow()
    return publication


def unpublish(session: Session, submission: Submission) -> bool:
    """Take `submission` off the leaderboard; False if it was not on it."""
    publication = session.scalar(select(Publication).where(
        Publication.submission_id == submission.id))
    if publication is None:
        return False
    session.delete(publication)
    return True


def published_among(session: Session, submission_ids: Iterable[int]) -> set[int]:
    """Which of these submissions are on a leaderboard (one query for all of them)."""
    ids = list(submission_ids)
    if not ids:
        return set()
    return set(session.scalars(select(Publication.submission_id)
                               .where(Publication.submission_id.in_(ids))))


def leaderboard(session: Session, split: Split, reference_set: ReferenceSet,
                sort: str = DEFAULT_SORT, descending: bool = True) -> list[Entry]:
    """The split's published submissions scored against `reference_set`, best first by
    `sort` (a key of METRIC_KEYS); ties share a rank."""
    if sort not in METRIC_KEYS:
        raise ValueError(f"unknown metric {sort!r}; choose one of {', '.join(METRIC_KEYS)}")
    rows = session.execute(
        select(Publication, Submission, Team, Score)
        .join(Submission, Publication.submission_id == Submission.id)
        .join(Team, Publication.team_id == Team.id)
        .join(Score, (Score.submission_id == Submission.id)
              & (Score.reference_set_id == reference_set.id))
        .where(Publication.split_id == split.id)).all()
    # (entry, tie-break): among equal scores, by publication (the baseline first)
    unranked = [(Entry(rank=0, team=row.Team.name, submission_id=row.Submission.id,
                       method_name=row.Submission.method_name,
                       description=row.Submission.description,
                       paper_url=row.Submission.paper_url,
                       published_at=row.Publication.published_at,
                       scores=dict(row.Score.corpus),
                       intervals=dict(row.Score.intervals or {})), -row.Publication.id)
                for row in rows]
    if reference_set.human_scores:
        unranked.append((Entry(
            rank=0, team=HUMAN, submission_id=None, method_name="Human captions",
            description=f"one more caption per image than the {reference_set.name} "
                        f"references, from another annotator, scored against them",
            paper_url=None, published_at=reference_set.created_at,
            scores=dict(reference_set.human_scores), baseline=True), 0))
    missing = float("-inf") if descending else float("inf")
    unranked.sort(key=lambda pair: (pair[0].scores.get(sort, missing), pair[1]),
                  reverse=descending)
    entries: list[Entry] = []
    for entry, _ in unranked:
        tied = entries and entries[-1].scores.get(sort) == entry.scores.get(sort)
        entries.append(dataclasses.replace(
            entry, rank=entries[-1].rank if tied else len(entries) + 1))
    return entries
