"""The JSON shapes of the API (pydantic), built from the database rows.

Reference captions have no schema here at all: no response can carry them. Per-image
scores appear only through `/api/submissions/{id}/per-image`, for public splits.
"""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from capeval.server.models import Challenge, ReferenceSet, Score, Split, Submission
from capeval.server.services.leaderboards import Entry


class ReferenceSetOut(BaseModel):
    name: str = Field(examples=["c5"])
    num_images: int
    refs_per_image: int

    @classmethod
    def of(cls, rs: ReferenceSet) -> ReferenceSetOut:
        return cls(name=rs.name, num_images=rs.num_images, refs_per_image=rs.refs_per_image)


class SplitOut(BaseModel):
    name: str = Field(examples=["val2014"])
    public: bool = Field(description="public splits return per-image scores to the team")
    daily_limit: int | None
    total_limit: int | None
    reference_sets: list[ReferenceSetOut]

    @classmethod
    def of(cls, split: Split) -> SplitOut:
        return cls(name=split.name, public=split.public, daily_limit=split.daily_limit,
                   total_limit=split.total_limit,
                   reference_sets=[ReferenceSetOut.of(rs) for rs in split.reference_sets])


class ChallengeOut(BaseModel):
    slug: str
    title: str
    description: str
    splits: list[SplitOut]

    @classmethod
    def of(cls, challenge: Challenge) -> ChallengeOut:
        return cls(slug=challenge.slug, title=challenge.title,
                   description=challenge.description,
                   splits=[SplitOut.of(s) for s in challenge.splits])


class ScoreOut(BaseModel):
    reference_set: str
    corpus: dict[str, float]
    intervals: dict[str, list[float]] | None = Field(
        None, description="95 % bootstrap interval [lower, upper] of each corpus score")
    signature: str
    per_image_url: str | None = Field(
        description="per-image scores (public splits only), JSON; add ?format=csv for CSV")


class SubmissionOut(BaseModel):
    id: int
    team: str
    challenge: str
    split: str
    status: str = Field(examples=["scored"])
    reason: str | None = Field(description="why it failed, and what to do (failed only)")
    filename: str
    num_captions: int
    method_name: str
    description: str
    paper_url: str | None
    attempts: int
    published: bool
    created_at: datetime
    updated_at: datetime
    scores: list[ScoreOut]

    @classmethod
    def of(cls, sub: Submission, published: bool) -> SubmissionOut:
        scores = []
        for score in sorted(sub.scores, key=lambda s: s.reference_set_id):
            scores.append(_score_out(sub, score))
        return cls(id=sub.id, team=sub.team.name, challenge=sub.split.challenge.slug,
                   split=sub.split.name, status=str(sub.status), reason=sub.reason,
                   filename=sub.filename, num_captions=sub.num_captions,
                   method_name=sub.method_name, description=sub.description,
                   paper_url=sub.paper_url, attempts=sub.attempts, published=published,
                   created_at=sub.created_at, updated_at=sub.updated_at, scores=scores)


def _score_out(sub: Submission, score: Score) -> ScoreOut:
    name = score.reference_set.name
    url = (f"/api/submissions/{sub.id}/per-image?reference_set={name}"
           if sub.split.public else None)
    return ScoreOut(reference_set=name, corpus=score.corpus, intervals=score.intervals,
                    signature=score.signature, per_image_url=url)


class StatusOut(BaseModel):
    id: int
    status: str = Field(examples=["scoring"])
    reason: str | None = Field(description="why it failed, and what to do (failed only)")
    updated_at: datetime


class SubmissionsOut(BaseModel):
    submissions: list[SubmissionOut]


class LeaderboardOut(BaseModel):
    challenge: str
    split: str
    reference_set: str
    sort: str
    entries: list[Entry]  # a dataclass of the service; pydantic validates it as is


class DescriptionIn(BaseModel):
    method_name: str | None = Field(None, max_length=200)
    description: str | None = Field(None, max_length=5000)
    paper_url: str | None = Field(None, max_length=500)


class PrincipalOut(BaseModel):
    role: str | None = Field(description="team, admin, or null (anonymous)")
    team: str | None
    token_prefix: str | None


class HealthOut(BaseModel):
    status: str = Field(examples=["ok"])
    database: str
    queue: str
    version: str
    process: int = Field(description="the id of the server process that answered "
                         "(capeval serve --workers N runs N)")


class RescoreOut(BaseModel):
    queued: list[int]


class CaptionIn(BaseModel):
    slot_id: int = Field(description="the image slot of the annotation page (data-slot)")
    caption: str


class CaptionSavedOut(BaseModel):
    saved: bool
    next: str = Field(examples=["/annotate?slot=12"],
                      description="the page to show next: the annotator's next image, or "
                                  "/annotate for a new one")


class CaptionProblemOut(BaseModel):
    rule: str = Field(examples=["min_words"],
                      description="empty, min_words, there_is, duplicate or lease")
    message: str = Field(description="what to change, in the annotator's words")


class CaptionRefusedOut(BaseModel):
    problems: list[CaptionProblemOut]


class CampaignProgressOut(BaseModel):
    captions: int = Field(description="captions written so far")
    slots: int = Field(description="captions the campaign asks for (images x captions "
                                   "per image)")
    images: int
    complete_images: int = Field(description="images with all their captions")
    fraction: float = Field(description="captions / slots")
