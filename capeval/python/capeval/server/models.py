"""The server's schema (SQLAlchemy 2, typed mappings) and the submission lifecycle.

challenge -> splits -> reference sets; teams -> members, API tokens, submissions ->
scores (one per reference set of the split) ; a team's publication per split names the
scored submission it shows on the public leaderboard. Caption collection: campaign ->
images -> caption slots, held by the campaign's annotators (see the section below).

Large payloads (results files, reference captions, per-image scores) are stored as
gzip-compressed JSON in binary columns, so a submission row and everything computed
from it live in one database that backups and transactions cover. Every change to this
file needs an Alembic migration (`alembic/versions/`); a test compares the migrated
schema with these models.
"""

from __future__ import annotations

import enum
import gzip
import json
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Enum,
    ForeignKey,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    TypeDecorator,
    UniqueConstraint,
    event,
    insert,
    inspect,
    update,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column, relationship

# Stable constraint names, so that migrations can name what they alter on every database.
NAMING_CONVENTION = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_N_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


def utcnow() -> datetime:
    return datetime.now(UTC)


def pack_json(value: Any) -> bytes:
    """JSON, UTF-8, gzip: the format of the binary payload columns."""
    return gzip.compress(json.dumps(value, ensure_ascii=False).encode("utf-8"), mtime=0)


def unpack_json(blob: bytes) -> Any:
    return json.loads(gzip.decompress(blob).decode("utf-8"))


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING_CONVENTION)


def _enum(cls: type[enum.Enum]) -> Enum:
    """A string column holding the enum's values ("team", "scored"), checked by the
    database, portable (no native ENUM type to migrate on PostgreSQL)."""
    return Enum(cls, native_enum=False, length=16, create_constraint=True,
                values_callable=lambda members: [m.value for m in members])


class UTCDateTime(TypeDecorator):
    """A timestamp that comes back timezone-aware (UTC) on every database: SQLite keeps
    no time zone, so its values are marked UTC on the way out."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        return value.astimezone(UTC) if value is not None and value.tzinfo else value

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            return value.replace(tzinfo=UTC)
        return value


def _timestamp() -> Mapped[datetime]:
    return mapped_column(UTCDateTime, default=utcnow, nullable=False)


class Challenge(Base):
    __tablename__ = "challenges"

    id: Mapped[int] = mapped_column(primary_key=True)
    slug: Mapped[str] = mapped_column(String(64), unique=True)
    title: Mapped[str] = mapped_column(String(200))
    description: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = _timestamp()

    splits: Mapped[list[Split]] = relationship(back_populates="challenge",
                                               cascade="all, delete-orphan",
                                               order_by="Split.id")


class Split(Base):
    """A set of images teams submit captions for. A public split returns per-image scores
    to the submitting team; a private one returns corpus scores only and never reveals
    its references."""

    __tablename__ = "splits"
    __table_args__ = (UniqueConstraint("challenge_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    challenge_id: Mapped[int] = mapped_column(ForeignKey("challenges.id", ondelete="CASCADE"))
    #: As COCO names its files: "val2014", "test2014", ...
    name: Mapped[str] = mapped_column(String(64))
    public: Mapped[bool] = mapped_column(Boolean, default=False)
    #: Submissions per team: per UTC day and in total (None: unlimited).
    #: No column default: None is a real value here (the services' default is 1 and 5).
    daily_limit: Mapped[int | None] = mapped_column(Integer)
    total_limit: Mapped[int | None] = mapped_column(Integer)

    challenge: Mapped[Challenge] = relationship(back_populates="splits")
    reference_sets: Mapped[list[ReferenceSet]] = relationship(back_populates="split",
                                                              cascade="all, delete-orphan",
                                                              order_by="ReferenceSet.id")


class ReferenceSet(Base):
    """Reference captions of a split, e.g. "c5" (5 per image) or "c40" (40 per image for
    a subset). `captions` holds {image_id: [caption, ...]} packed (see `pack_json`)."""

    __tablename__ = "reference_sets"
    __table_args__ = (UniqueConstraint("split_id", "name"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    split_id: Mapped[int] = mapped_column(ForeignKey("splits.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(32))
    refs_per_image: Mapped[int] = mapped_column(Integer)
    num_images: Mapped[int] = mapped_column(Integer)
    #: SHA-256 of the packed captions: names the exact references in score signatures.
    checksum: Mapped[str] = mapped_column(String(64))
    captions: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    created_at: Mapped[datetime] = _timestamp()
    #: The human baseline (Chen et al. 2015, Section 4.1): one more human caption per
    #: image than the references use, {image_id: caption} packed, and its scores against
    #: them (the leaderboard's "Human" row). None when the set has no held-out captions.
    human_captions: Mapped[bytes | None] = mapped_column(LargeBinary, deferred=True)
    human_scores: Mapped[dict[str, float] | None] = mapped_column(JSON)
    human_signature: Mapped[str | None] = mapped_column(String(500))
    #: The campaign the references were collected in, if they were.
    campaign_id: Mapped[int | None] = mapped_column(
        ForeignKey("campaigns.id", ondelete="SET NULL"))

    split: Mapped[Split] = relationship(back_populates="reference_sets")


class Team(Base):
    __tablename__ = "teams"

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    created_at: Mapped[datetime] = _timestamp()

    members: Mapped[list[Member]] = relationship(back_populates="team",
                                                 cascade="all, delete-orphan")
    tokens: Mapped[list[ApiToken]] = relationship(back_populates="team",
                                                  cascade="all, delete-orphan")


class Member(Base):
    __tablename__ = "members"
    __table_args__ = (UniqueConstraint("team_id", "email"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    name: Mapped[str] = mapped_column(String(100))
    email: Mapped[str] = mapped_column(String(254))

    team: Mapped[Team] = relationship(back_populates="members")


class Role(enum.StrEnum):
    TEAM = "team"  # acts for its team
    ADMIN = "admin"  # manages challenges, splits, teams and reference sets


class ApiToken(Base):
    """A bearer token. Only its SHA-256 is stored (see `capeval.server.tokens`); `prefix`
    (the first characters) lets people tell their tokens apart."""

    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(primary_key=True)
    role: Mapped[Role] = mapped_column(_enum(Role))
    team_id: Mapped[int | None] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    label: Mapped[str] = mapped_column(String(100), default="")
    created_at: Mapped[datetime] = _timestamp()
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    team: Mapped[Team | None] = relationship(back_populates="tokens")


class Status(enum.StrEnum):
    RECEIVED = "received"
    VALIDATED = "validated"
    QUEUED = "queued"
    SCORING = "scoring"
    SCORED = "scored"
    FAILED = "failed"


#: The lifecycle: received -> validated -> queued -> scoring -> scored | failed. A job
#: interrupted while scoring goes back to queued (retried); scored and failed
#: submissions can be queued again (rescoring after a metric upgrade).
TRANSITIONS: dict[Status, frozenset[Status]] = {
    Status.RECEIVED: frozenset({Status.VALIDATED, Status.FAILED}),
    Status.VALIDATED: frozenset({Status.QUEUED, Status.FAILED}),
    Status.QUEUED: frozenset({Status.SCORING, Status.FAILED}),
    Status.SCORING: frozenset({Status.SCORED, Status.FAILED, Status.QUEUED}),
    Status.SCORED: frozenset({Status.QUEUED}),
    Status.FAILED: frozenset({Status.QUEUED}),
}


class LifecycleError(ValueError):
    """A status change the lifecycle does not allow."""


class Submission(Base):
    __tablename__ = "submissions"

    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"),
                                         index=True)
    split_id: Mapped[int] = mapped_column(ForeignKey("splits.id", ondelete="CASCADE"),
                                          index=True)
    status: Mapped[Status] = mapped_column(_enum(Status), default=Status.RECEIVED, index=True)
    #: Why it failed, in words a team can act on (None unless failed).
    reason: Mapped[str | None] = mapped_column(Text)
    method_name: Mapped[str] = mapped_column(String(200), default="")
    description: Mapped[str] = mapped_column(Text, default="")
    paper_url: Mapped[str | None] = mapped_column(String(500))
    filename: Mapped[str] = mapped_column(String(255))
    #: The uploaded COCO results list, packed (see `pack_json`).
    results: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    num_captions: Mapped[int] = mapped_column(Integer, default=0)
    #: Scoring attempts started (a crashed worker's job is retried).
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    #: Attempts since it was last queued whose worker died before finishing: bounded
    #: (`ScoringLimits.max_attempts`), so a job that kills every worker stops being retried.
    lost_attempts: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    created_at: Mapped[datetime] = _timestamp()
    updated_at: Mapped[datetime] = mapped_column(UTCDateTime, default=utcnow, onupdate=utcnow)

    team: Mapped[Team] = relationship()
    split: Mapped[Split] = relationship()
    scores: Mapped[list[Score]] = relationship(back_populates="submission",
                                               cascade="all, delete-orphan")

    def advance(self, status: Status, reason: str | None = None) -> None:
        """Move to `status`; raises `LifecycleError` for a change the lifecycle forbids.
        Failing needs a reason; any other status clears it."""
        status = Status(status)
        if status not in TRANSITIONS[self.status]:
            raise LifecycleError(f"submission {self.id}: cannot go from {self.status} to "
                                 f"{status}")
        if status is Status.FAILED and not reason:
            raise LifecycleError(f"submission {self.id}: a failed submission needs a reason")
        self.status = status
        self.reason = reason if status is Status.FAILED else None


class Score(Base):
    """The scores of one submission against one reference set of its split."""

    __tablename__ = "scores"
    __table_args__ = (UniqueConstraint("submission_id", "reference_set_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    submission_id: Mapped[int] = mapped_column(
        ForeignKey("submissions.id", ondelete="CASCADE"))
    reference_set_id: Mapped[int] = mapped_column(
        ForeignKey("reference_sets.id", ondelete="CASCADE"))
    #: {"Bleu_4": 0.19, "CIDEr": 0.6, ...}
    corpus: Mapped[dict[str, float]] = mapped_column(JSON)
    #: Per-image scores, packed; stored for public splits only.
    per_image: Mapped[bytes | None] = mapped_column(LargeBinary, deferred=True)
    #: 95 % bootstrap interval of each corpus score, {"CIDEr": [lower, upper], ...}
    #: (`capeval.significance`, computed when scored; None for scores from before).
    intervals: Mapped[dict[str, list[float]] | None] = mapped_column(JSON, nullable=True)
    #: What was computed (tokenizer, metric versions, parameters, references checksum).
    signature: Mapped[str] = mapped_column(String(500))
    created_at: Mapped[datetime] = _timestamp()

    submission: Mapped[Submission] = relationship(back_populates="scores")
    reference_set: Mapped[ReferenceSet] = relationship()


class Publication(Base):
    """The scored submission a team shows on a split's public leaderboard (at most one)."""

    __tablename__ = "publications"
    __table_args__ = (UniqueConstraint("team_id", "split_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    team_id: Mapped[int] = mapped_column(ForeignKey("teams.id", ondelete="CASCADE"))
    split_id: Mapped[int] = mapped_column(ForeignKey("splits.id", ondelete="CASCADE"))
    submission_id: Mapped[int] = mapped_column(
        ForeignKey("submissions.id", ondelete="CASCADE"))
    published_at: Mapped[datetime] = _timestamp()

    submission: Mapped[Submission] = relationship()


class LeaderboardVersion(Base):
    """One row: a counter that every change able to alter a leaderboard bumps, in its own
    transaction (services/leaderboard_cache.py), so that processes serving leaderboards
    from memory can tell, by reading one row, whether theirs are current."""

    __tablename__ = "leaderboard_version"

    id: Mapped[int] = mapped_column(primary_key=True)
    value: Mapped[int] = mapped_column(Integer, default=0)


# What alters a leaderboard bumps LeaderboardVersion in the same transaction.

#: Set in `Session.info` when the session's transaction bumped the counter.
LEADERBOARDS_CHANGED = "capeval.leaderboards_changed"

#: Objects whose every change can alter a leaderboard (None), or only some attributes.
_WATCHED: dict[type, frozenset[str] | None] = {
    Publication: None,
    Score: None,
    ReferenceSet: None,
    Submission: frozenset({"method_name", "description", "paper_url"}),
    Team: frozenset({"name"}),
    Split: frozenset({"name", "public"}),
    Challenge: frozenset({"slug", "title"}),
}


def _change_alters_leaderboards(obj: Any) -> bool:
    """Whether the pending changes of `obj`, a loaded object, can alter a leaderboard."""
    if type(obj) not in _WATCHED:
        return False
    watched = _WATCHED[type(obj)]
    state = inspect(obj)
    return watched is None or any(state.attrs[a].history.has_changes() for a in watched)


@event.listens_for(Session, "before_flush")
def _bump_on_change(session: Session, _context: Any, _instances: Any) -> None:
    touched = (any(type(o) in _WATCHED for o in (*session.new, *session.deleted))
               or any(_change_alters_leaderboards(o) for o in session.dirty))
    if touched:
        # On the connection, not the session: a session-level statement would flush
        # (and come back here).
        connection = session.connection()
        bumped = connection.execute(
            update(LeaderboardVersion).where(LeaderboardVersion.id == 1)
            .values(value=LeaderboardVersion.value + 1))
        if bumped.rowcount == 0:  # a database made without the migration's first row
            connection.execute(insert(LeaderboardVersion).values(id=1, value=1))
        session.info[LEADERBOARDS_CHANGED] = True


# ------------------------------------------------------------------ caption collection
# campaign -> images -> caption slots (captions_per_image each); annotators hold slots.
# A slot is free (no annotator), leased (an annotator until `leased_until`) or done (a
# caption): captions can never outnumber an image's slots, and the unique
# (image, annotator) pair keeps an annotator from holding two slots of one image.


class Campaign(Base):
    """A caption collection campaign (Chen et al. 2015, Section 2): images shown to
    annotators with fixed instructions until each has `captions_per_image` captions."""

    __tablename__ = "campaigns"

    id: Mapped[int] = mapped_column(primary_key=True)
    slug: Mapped[str] = mapped_column(String(64), unique=True)
    title: Mapped[str] = mapped_column(String(200))
    instructions: Mapped[str] = mapped_column(Text)
    captions_per_image: Mapped[int] = mapped_column(Integer)
    min_words: Mapped[int] = mapped_column(Integer)
    #: How long a page may hold an image before it goes back to the pool.
    lease_seconds: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = _timestamp()

    images: Mapped[list[CampaignImage]] = relationship(back_populates="campaign",
                                                       cascade="all, delete-orphan",
                                                       order_by="CampaignImage.id")
    annotators: Mapped[list[Annotator]] = relationship(back_populates="campaign",
                                                       cascade="all, delete-orphan",
                                                       order_by="Annotator.id")


class CampaignImage(Base):
    """One image of a campaign: its bytes (an upload) or a path on the server (a folder
    the organiser named), and its COCO image id."""

    __tablename__ = "campaign_images"
    __table_args__ = (UniqueConstraint("campaign_id", "image_id"),
                      UniqueConstraint("campaign_id", "file_name"))

    id: Mapped[int] = mapped_column(primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"),
                                             index=True)
    image_id: Mapped[int] = mapped_column(Integer)
    file_name: Mapped[str] = mapped_column(String(255))
    content_type: Mapped[str] = mapped_column(String(64))
    data: Mapped[bytes | None] = mapped_column(LargeBinary, deferred=True)
    path: Mapped[str | None] = mapped_column(String(1000))

    campaign: Mapped[Campaign] = relationship(back_populates="images")
    slots: Mapped[list[CaptionSlot]] = relationship(back_populates="image",
                                                    cascade="all, delete-orphan",
                                                    order_by="CaptionSlot.slot")


class Annotator(Base):
    """Someone invited to a campaign; signs in with an invitation token (only its SHA-256
    is stored, as for API tokens)."""

    __tablename__ = "annotators"

    id: Mapped[int] = mapped_column(primary_key=True)
    campaign_id: Mapped[int] = mapped_column(ForeignKey("campaigns.id", ondelete="CASCADE"),
                                             index=True)
    name: Mapped[str] = mapped_column(String(100))
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    prefix: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = _timestamp()
    revoked_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    campaign: Mapped[Campaign] = relationship(back_populates="annotators")


class CaptionSlot(Base):
    """One of an image's `captions_per_image` places for a caption."""

    __tablename__ = "caption_slots"
    __table_args__ = (UniqueConstraint("image_id", "slot"),
                      UniqueConstraint("image_id", "annotator_id"))

    id: Mapped[int] = mapped_column(primary_key=True)
    image_id: Mapped[int] = mapped_column(ForeignKey("campaign_images.id", ondelete="CASCADE"),
                                          index=True)
    #: 0 .. captions_per_image - 1; a reference set takes the first slots, the human
    #: baseline the one after them.
    slot: Mapped[int] = mapped_column(Integer)
    annotator_id: Mapped[int | None] = mapped_column(
        ForeignKey("annotators.id", ondelete="SET NULL"), index=True)
    leased_until: Mapped[datetime | None] = mapped_column(UTCDateTime)
    caption: Mapped[str | None] = mapped_column(Text)
    #: Soft checks for the organiser to review (possible proper names, speech, ...).
    flags: Mapped[list[str]] = mapped_column(JSON, default=list)
    #: When the annotator took the image (orders their history) and last saved a caption.
    assigned_at: Mapped[datetime | None] = mapped_column(UTCDateTime)
    captioned_at: Mapped[datetime | None] = mapped_column(UTCDateTime)

    image: Mapped[CampaignImage] = relationship(back_populates="slots")
    annotator: Mapped[Annotator | None] = relationship()
