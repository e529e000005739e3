"""Caption collection campaigns: images, invitations, leases, captions, progress.

An organiser creates a campaign, adds images (uploaded bytes or files in a folder on
the server) and invites annotators; each image gets `captions_per_image` slots. An
annotator's page claims one slot at a time: a free slot, or one whose lease ran out (an
abandoned page gives its image back to the pool), never a second slot of an image the
annotator already holds. A claim is one conditional UPDATE (free or expired -> mine),
so two pages racing for a slot cannot both win, on SQLite or PostgreSQL; captions live
in the slots, so an image can never have more captions than its quota.

Each function adds to the session it is given; the caller commits.
"""

from __future__ import annotations

import re
import secrets
from collections import Counter
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path

from sqlalchemy import and_, func, insert, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from capeval.server.models import (
    Annotator,
    Campaign,
    CampaignImage,
    CaptionSlot,
    utcnow,
)
from capeval.server.services import caption_rules
from capeval.server.services.admin import SLUG  # the same rule as a challenge's
from capeval.server.services.caption_rules import Problem
from capeval.server.tokens import hash_token

INVITATION_PREFIX = "cpa_"
IMAGE_TYPES = {".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".png": "image/png",
               ".gif": "image/gif", ".webp": "image/webp"}
#: COCO file names carry the image id: COCO_val2014_000000391895.jpg -> 391895.
COCO_ID = re.compile(r"(\d+)\.[A-Za-z]+$")


class CampaignError(ValueError):
    """A request about a campaign that cannot be done as asked (the message says why)."""


class CaptionRefused(ValueError):
    """A caption that breaks the rules; `problems` says which, in the annotator's words."""

    def __init__(self, problems: list[Problem]):
        super().__init__("; ".join(p.message for p in problems))
        self.problems = problems


def create_campaign(session: Session, slug: str, title: str, *, captions_per_image: int = 5,
                    min_words: int = caption_rules.MIN_WORDS, lease_seconds: int = 900,
                    instructions: str = caption_rules.INSTRUCTIONS) -> Campaign:
    if not SLUG.match(slug):
        raise CampaignError(f"campaign slug {slug!r}: use lower-case letters, digits and "
                            f"dashes, e.g. coco-test-captions")
    if session.scalar(select(Campaign).where(Campaign.slug == slug)):
        raise CampaignError(f"campaign {slug} exists already")
    if captions_per_image < 1 or min_words < 0 or lease_seconds < 10:
        raise CampaignError("captions per image >= 1, minimum words >= 0, lease >= 10 s")
    campaign = Campaign(slug=slug, title=title, instructions=instructions,
                        captions_per_image=captions_per_image, min_words=min_words,
                        lease_seconds=lease_seconds)
    session.add(campaign)
    return campaign


def get_campaign(session: Session, slug: str) -> Campaign:
    campaign = session.scalar(select(Campaign).where(Campaign.slug == slug))
    if campaign is None:
        known = ", ".join(session.scalars(select(Campaign.slug))) or "none yet"
        raise CampaignError(f"no campaign {slug!r} (campaigns: {known})")
    return campaign


@dataclass(frozen=True)
class NewImage:
    """An image to add: its file name and its bytes (an upload) or its path on the
    server (or, for captions imported from elsewhere, no file, and its captions); the
    image id is the number in a COCO file name unless given."""

    file_name: str
    data: bytes | None = None
    path: str | Path | None = None
    image_id: int | None = None
    no_file: bool = False
    captions: tuple[str, ...] = ()


def add_images(session: Session, campaign: Campaign, new: list[NewImage]) -> list[CampaignImage]:
    """Add images, each with its `captions_per_image` slots (the first filled with its
    `captions`, if any). Image ids not given or not in a COCO file name are numbered
    after the largest one. Inserted in bulk: 40,000 images take seconds, not minutes."""
    session.flush()
    existing = session.execute(select(CampaignImage.image_id, CampaignImage.file_name)
                               .where(CampaignImage.campaign_id == campaign.id)).all()
    taken, names = {r.image_id for r in existing}, {r.file_name for r in existing}
    quota = campaign.captions_per_image
    rows, captions = [], []
    for item in new:
        if item.no_file != (item.data is None and item.path is None) or (
                item.data is not None and item.path is not None):
            raise CampaignError(f"{item.file_name}: give the image's bytes or its path")
        content_type = IMAGE_TYPES.get(Path(item.file_name).suffix.lower())
        if content_type is None:
            raise CampaignError(f"{item.file_name}: not an image this server shows (use "
                                f"{', '.join(sorted(IMAGE_TYPES))})")
        if item.file_name in names:
            raise CampaignError(f"{item.file_name}: campaign {campaign.slug} has this "
                                f"image already")
        image_id = item.image_id
        if image_id is None:
            match = COCO_ID.search(item.file_name)
            image_id = int(match.group(1)) if match else max(taken, default=0) + 1
        if image_id in taken:
            raise CampaignError(f"{item.file_name}: image id {image_id} is taken in "
                                f"campaign {campaign.slug}; rename the file or give its id")
        if len(item.captions) > quota:
            raise CampaignError(
                f"image {image_id}: {len(item.captions)} captions but campaign "
                f"{campaign.slug} takes {quota} per image; create the campaign with more "
                f"captions per image")
        rows.append({"campaign_id": campaign.id, "image_id": image_id,
                     "file_name": item.file_name, "content_type": content_type,
                     "data": item.data,
                     "path": None if item.path is None else str(Path(item.path).resolve())})
        captions.append(list(item.captions) + [None] * (quota - len(item.captions)))
        taken.add(image_id)
        names.add(item.file_name)
    if not rows:
        return []
    ids = session.scalars(insert(CampaignImage).returning(
        CampaignImage.id, sort_by_parameter_order=True), rows).all()
    now = utcnow()
    session.execute(insert(CaptionSlot), [
        {"image_id": row_id, "slot": slot, "caption": caption,
         "flags": caption_rules.flags(caption) if caption else [],
         "captioned_at": now if caption else None, "annotator_id": None,
         "leased_until": None, "assigned_at": None}
        for row_id, caps in zip(ids, captions, strict=True)
        for slot, caption in enumerate(caps)])
    session.expire(campaign, ["images"])
    wanted = set(ids)
    return [img for img in session.scalars(
        select(CampaignImage).where(CampaignImage.campaign_id == campaign.id,
                                    CampaignImage.id.between(min(ids), max(ids)))
        .order_by(CampaignImage.id)) if img.id in wanted]


def add_folder(session: Session, campaign: Campaign, folder: str | Path) -> list[CampaignImage]:
    """Every image file directly in `folder` (sorted by name), served from there."""
    folder = Path(folder)
    if not folder.is_dir():
        raise CampaignError(f"{folder}: no such folder on the server")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_TYPES)
    if not files:
        raise CampaignError(f"{folder}: no images ({', '.join(sorted(IMAGE_TYPES))})")
    return add_images(session, campaign, [NewImage(p.name, path=p) for p in files])


def invite(session: Session, campaign: Campaign, name: str) -> str:
    """An annotator's invitation token; returned to be shown once (its hash is kept)."""
    if not name.strip():
        raise CampaignError("an annotator needs a name (or a label such as worker-17)")
    token = INVITATION_PREFIX + secrets.token_urlsafe(32)
    session.add(Annotator(campaign=campaign, name=name.strip(), token_hash=hash_token(token),
                          prefix=token[: len(INVITATION_PREFIX) + 6]))
    return token


def annotator_for(session: Session, token: str) -> Annotator | None:
    """The live annotator of an invitation token, or None."""
    row = session.scalar(select(Annotator).where(Annotator.token_hash == hash_token(token)))
    return None if row is None or row.revoked_at is not None else row


def _claimable(now: datetime):
    return and_(CaptionSlot.caption.is_(None),
                or_(CaptionSlot.annotator_id.is_(None), CaptionSlot.leased_until <= now))


def claim(session: Session, annotator: Annotator, *, now: datetime | None = None
          ) -> CaptionSlot | None:
    """The slot this annotator's page should show next: the one it holds (lease renewed),
    else a newly claimed one, else None (nothing left for this annotator). May roll the
    session back (when two pages of one annotator claim at once): call it first."""
    now = now or utcnow()
    lease = timedelta(seconds=annotator.campaign.lease_seconds)
    annotator_id, campaign_id = annotator.id, annotator.campaign_id
    while True:
        # (a lease that ran out is still this page's while nobody else took the slot)
        held = session.scalar(select(CaptionSlot).where(
            CaptionSlot.annotator_id == annotator_id, CaptionSlot.caption.is_(None))
            .order_by(CaptionSlot.assigned_at))
        if held is not None:
            held.leased_until = now + lease
            return held
        mine = select(CaptionSlot.image_id).where(CaptionSlot.annotator_id == annotator_id)
        candidates = session.scalars(
            select(CaptionSlot.id).join(CampaignImage)
            .where(CampaignImage.campaign_id == campaign_id, _claimable(now),
                   CaptionSlot.image_id.not_in(mine))
            .order_by(CaptionSlot.image_id, CaptionSlot.slot).limit(50)).all()
        if not candidates:
            return None
        try:
            for slot_id in candidates:
                won = session.execute(
                    update(CaptionSlot).where(CaptionSlot.id == slot_id, _claimable(now))
                    .values(annotator_id=annotator_id, leased_until=now + lease,
                            assigned_at=now)
                    .execution_options(synchronize_session=False)).rowcount == 1
                if won:
                    return session.get(CaptionSlot, slot_id, populate_existing=True)
        except IntegrityError:  # another page of this annotator took a slot of that image
            session.rollback()


def save_caption(session: Session, annotator: Annotator, slot_id: int, text: str, *,
                 now: datetime | None = None) -> CaptionSlot:
    """Store (or correct) the annotator's caption in their slot; raises CaptionRefused
    with every rule it breaks, or if the slot went to someone else meanwhile."""
    now = now or utcnow()
    slot = session.get(CaptionSlot, slot_id)
    if slot is None or slot.image.campaign_id != annotator.campaign_id:
        raise CampaignError(f"no image slot {slot_id} in campaign {annotator.campaign.slug}")
    if slot.annotator_id != annotator.id:
        raise CaptionRefused([Problem("lease", _lease_lost(annotator))])
    others = [s.caption for s in slot.image.slots if s.id != slot.id and s.caption]
    found = caption_rules.problems(text, min_words=annotator.campaign.min_words,
                                   others=others)
    if found:
        raise CaptionRefused(found)
    caption = " ".join(text.split())
    stored = session.execute(
        update(CaptionSlot).where(CaptionSlot.id == slot_id,
                                  CaptionSlot.annotator_id == annotator.id)
        .values(caption=caption, flags=caption_rules.flags(caption), captioned_at=now,
                leased_until=None)
        .execution_options(synchronize_session=False)).rowcount == 1
    if not stored:  # taken over between the read and the write
        raise CaptionRefused([Problem("lease", _lease_lost(annotator))])
    return session.get(CaptionSlot, slot_id, populate_existing=True)


def _lease_lost(annotator: Annotator) -> str:
    minutes = annotator.campaign.lease_seconds / 60
    return (f"This image went to another annotator: the page held it for more than "
            f"{minutes:g} minutes without saving. Your text is still in the box; copy it "
            f"if you want it, then go on to the next image.")


def history(session: Session, annotator: Annotator) -> list[CaptionSlot]:
    """The annotator's slots in the order they were given (for previous/next)."""
    return list(session.scalars(select(CaptionSlot).where(
        CaptionSlot.annotator_id == annotator.id).order_by(CaptionSlot.assigned_at,
                                                           CaptionSlot.id)))


@dataclass(frozen=True)
class Counts:
    images: int
    slots: int
    captions: int
    complete_images: int

    @property
    def fraction(self) -> float:
        return self.captions / self.slots if self.slots else 0.0


@dataclass(frozen=True)
class Progress(Counts):
    per_annotator: dict[str, int] = field(default_factory=dict)
    lengths: Counter = field(default_factory=Counter)  # words per caption -> count
    flagged: list[tuple[int, str, list[str]]] = field(default_factory=list)


def counts(session: Session, campaign: Campaign) -> Counts:
    """How far the campaign is, in three aggregate queries (what pages poll)."""
    in_campaign = CampaignImage.campaign_id == campaign.id
    per_image = (select(func.count(CaptionSlot.caption).label("done"))
                 .join(CaptionSlot.image).where(in_campaign)
                 .group_by(CaptionSlot.image_id).subquery())
    slots, captions = session.execute(
        select(func.count(CaptionSlot.id), func.count(CaptionSlot.caption))
        .join(CaptionSlot.image).where(in_campaign)).one()
    return Counts(
        images=session.scalar(select(func.count()).select_from(CampaignImage)
                              .where(in_campaign)),
        slots=slots, captions=captions,
        complete_images=session.scalar(select(func.count()).select_from(per_image).where(
            per_image.c.done == campaign.captions_per_image)))


def progress(session: Session, campaign: Campaign) -> Progress:
    """The counts, and the captions so far per annotator, their lengths, the flagged ones."""
    done = session.execute(
        select(CampaignImage.image_id, CaptionSlot.caption, CaptionSlot.flags,
               Annotator.name)
        .join(CaptionSlot.image).outerjoin(CaptionSlot.annotator)
        .where(CampaignImage.campaign_id == campaign.id,
               CaptionSlot.caption.is_not(None))).all()
    return Progress(
        **vars(counts(session, campaign)),
        per_annotator=dict(Counter(r.name or "(removed)" for r in done).most_common()),
        lengths=Counter(len(caption_rules.words(r.caption)) for r in done),
        flagged=[(r.image_id, r.caption, r.flags) for r in done if r.flags])
