"""What a campaign's captions become: COCO annotation files and reference sets, each with
its human baseline.

A reference set built from a campaign takes the first `refs_per_image` captions of every
image that has them (its slots in order); when the campaign collected one more, that
caption is the image's held-out human caption, scored against the references like a
submission (Chen et al. 2015, Section 4.1: the "Human" row of the leaderboard). A c5
set comes from a campaign of 6 captions per image, a c40 set from one of 41 on a subset.
Existing COCO files can be imported as a campaign's captions (e.g. to rebuild the
official references and their human agreement).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from capeval import io
from capeval.server.models import (
    Campaign,
    CampaignImage,
    CaptionSlot,
    ReferenceSet,
    Split,
    pack_json,
    utcnow,
)
from capeval.server.services import caption_rules
from capeval.server.services.campaigns import CampaignError, NewImage, add_images
from capeval.server.services.references import add_reference_set
from capeval.server.services.scoring import score_results


def captions_by_image(session: Session, campaign: Campaign) -> dict[int, list[str]]:
    """{image_id: [caption, ...]}, each image's captions in slot order, done slots only."""
    rows = session.execute(
        select(CampaignImage.image_id, CaptionSlot.caption)
        .join(CaptionSlot.image)
        .where(CampaignImage.campaign_id == campaign.id, CaptionSlot.caption.is_not(None))
        .order_by(CampaignImage.id, CaptionSlot.slot)).all()
    captions: dict[int, list[str]] = {}
    for image_id, caption in rows:
        captions.setdefault(image_id, []).append(caption)
    return captions


def export_annotations(session: Session, campaign: Campaign,
                       image_ids: Sequence[int] | None = None) -> dict:
    """A COCO caption annotation file of the campaign (or of `image_ids`, a split)."""
    images = session.scalars(select(CampaignImage).where(
        CampaignImage.campaign_id == campaign.id).order_by(CampaignImage.id)).all()
    if image_ids is not None:
        wanted = set(image_ids)
        unknown = sorted(wanted - {img.image_id for img in images})
        if unknown:
            raise CampaignError(f"campaign {campaign.slug} has no images {unknown[:5]}")
        images = [img for img in images if img.image_id in wanted]
    captions = captions_by_image(session, campaign)
    annotations, next_id = [], 1
    for img in images:
        for caption in captions.get(img.image_id, []):
            annotations.append({"image_id": img.image_id, "id": next_id, "caption": caption})
            next_id += 1
    return {"info": {"description": campaign.title, "date_created": utcnow().isoformat()},
            "images": [{"id": img.image_id, "file_name": img.file_name} for img in images],
            "annotations": annotations,
            "type": "captions"}


def import_captions(session: Session, campaign: Campaign,
                    annotations: str | os.PathLike[str] | bytes | Mapping,
                    extra: str | os.PathLike[str] | bytes | Sequence | None = None) -> int:
    """Captions collected elsewhere as the campaign's: a COCO annotation file (its
    images are added, without image files, where the campaign lacks them), then
    optionally a COCO results file whose caption per image goes in the next slot (a
    held-out human caption). Returns the captions stored."""
    references = io.load_references(annotations)
    held_out = io.load_results(extra) if extra is not None else {}
    unknown = sorted(set(held_out) - set(references))
    if unknown:
        raise CampaignError(f"the held-out captions name images the annotations do not "
                            f"have: {unknown[:5]}")
    session.flush()
    present = {img.image_id: img for img in session.scalars(
        select(CampaignImage).where(CampaignImage.campaign_id == campaign.id)
        .options(selectinload(CampaignImage.slots)))}
    stored = 0
    new = []
    for image_id, caps in references.items():
        caps = list(caps) + ([held_out[image_id]] if image_id in held_out else [])
        stored += len(caps)
        if image_id not in present:  # a new image: its captions go in with its slots
            new.append(NewImage(f"{image_id}.jpg", image_id=image_id, no_file=True,
                                captions=tuple(caps)))
            continue
        free = [s for s in present[image_id].slots if s.caption is None]
        if len(caps) > len(free):
            raise CampaignError(
                f"image {image_id}: {len(caps)} captions to import but {len(free)} free "
                f"slots (campaign {campaign.slug} takes {campaign.captions_per_image} per "
                f"image); create the campaign with more captions per image")
        for slot, caption in zip(free, caps, strict=False):
            slot.caption = caption
            slot.flags = caption_rules.flags(caption)
            slot.captioned_at = utcnow()
    add_images(session, campaign, new)
    return stored


def reference_set_from_campaign(session: Session, split: Split, name: str,
                                campaign: Campaign, refs_per_image: int | None = None,
                                image_ids: Sequence[int] | None = None) -> ReferenceSet:
    """The split's reference set `name` from the campaign: with `refs_per_image`, the
    first that many captions of every image that has them, the next one held out; with
    None, every image's captions but its last, which is held out (for imported files
    whose images have different numbers of references, as COCO's). The held-out
    captions, when every chosen image has one, are the set's human baseline.
    `image_ids`: only these images (one split of a campaign)."""
    if refs_per_image is not None and refs_per_image < 1:
        raise CampaignError("a reference set needs at least one caption per image")
    if session.scalar(select(ReferenceSet).where(ReferenceSet.split_id == split.id,
                                                 ReferenceSet.name == name)):
        raise CampaignError(f"split {split.name} has a reference set {name} already")
    captions = captions_by_image(session, campaign)
    if image_ids is not None:
        unknown = sorted(set(image_ids) - set(captions))
        if unknown:
            raise CampaignError(f"campaign {campaign.slug} has no captions for images "
                                f"{unknown[:5]}")
        captions = {i: captions[i] for i in image_ids}
    if refs_per_image is None:
        references = {i: caps[:-1] for i, caps in captions.items() if len(caps) > 1}
        human = {i: captions[i][-1] for i in references}
    else:
        references = {i: caps[:refs_per_image] for i, caps in captions.items()
                      if len(caps) >= refs_per_image}
        human = {i: captions[i][refs_per_image] for i in references
                 if len(captions[i]) > refs_per_image}
    if not references:
        raise CampaignError(f"campaign {campaign.slug}: no image has "
                            f"{refs_per_image or 2} captions yet")
    row = add_reference_set(session, split, name, references)
    row.campaign_id = campaign.id
    if len(human) == len(references):  # a baseline on every image, or none
        scored = score_results(human, name, row.checksum, references, public=False)
        row.human_captions = pack_json({str(i): c for i, c in human.items()})
        row.human_scores, row.human_signature = scored["corpus"], scored["signature"]
    return row
