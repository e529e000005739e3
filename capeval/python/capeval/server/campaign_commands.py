"""`capeval admin campaign ...`: caption collection campaigns from the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING

from capeval.server.services import caption_rules  # plain Python: cheap to import

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

EPILOG = """\
examples:
  capeval admin campaign create new-bench --title "New benchmark" --captions-per-image 6
  capeval admin campaign images new-bench /data/new-bench/images      # served from there
  capeval admin campaign invite new-bench worker-1 worker-2 worker-3  # one token each
  capeval admin campaign progress new-bench
  capeval admin campaign export new-bench -o new-bench-captions.json
  capeval admin campaign references new-bench new-bench test2026 c5 --refs-per-image 5
"""


def add_parsers(things) -> None:
    campaign = things.add_parser(
        "campaign", help="caption collection campaigns", epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Collect reference captions as MS COCO did: images, invited "
                    "annotators, the paper's instructions, a quota of captions per image.")
    verbs = campaign.add_subparsers(dest="action", required=True)
    create = verbs.add_parser("create", help="create a campaign")
    create.add_argument("slug", help="short name in URLs, e.g. new-bench")
    create.add_argument("--title", required=True)
    create.add_argument("--captions-per-image", type=int, default=5,
                        help="quota per image; one more than a reference set uses gives "
                             "its human baseline (default: 5)")
    create.add_argument("--min-words", type=int, default=caption_rules.MIN_WORDS,
                        help=f"refuse shorter captions (default: {caption_rules.MIN_WORDS})")
    create.add_argument("--lease-minutes", type=float, default=15.0,
                        help="how long a page holds an image before it returns to the "
                             "pool (default: 15)")
    create.add_argument("--instructions", type=Path,
                        help="a text file of instructions (default: the paper's)")
    images = verbs.add_parser("images", help="add images: a folder (served from there) or "
                                             "files (stored in the database)")
    images.add_argument("slug")
    images.add_argument("paths", nargs="+", type=Path)
    invite = verbs.add_parser("invite", help="invite annotators: prints name, token and "
                                             "invitation link of each, once")
    invite.add_argument("slug")
    invite.add_argument("names", nargs="+", help="a name or label per annotator")
    invite.add_argument("--server", default="http://127.0.0.1:8000",
                        help="the server's address, for the invitation links "
                             "(default: http://127.0.0.1:8000)")
    progress = verbs.add_parser("progress", help="captions so far, per annotator, lengths")
    progress.add_argument("slug")
    export = verbs.add_parser("export", help="the captions as a COCO annotation file")
    export.add_argument("slug")
    export.add_argument("-o", "--output", type=Path, required=True)
    export.add_argument("--images-of", type=Path, metavar="COCO_FILE",
                        help="only the images of this COCO file (a split)")
    imp = verbs.add_parser("import", help="captions collected elsewhere (COCO files)")
    imp.add_argument("slug")
    imp.add_argument("annotations", type=Path, help="COCO caption annotation file")
    imp.add_argument("--held-out", type=Path,
                     help="COCO results file: one more caption per image (human baseline)")
    refs = verbs.add_parser("references", help="make a split's reference set (with its "
                                               "human baseline) from the captions")
    refs.add_argument("slug")
    refs.add_argument("challenge")
    refs.add_argument("split")
    refs.add_argument("name", help="e.g. c5 or c40")
    refs.add_argument("--refs-per-image", type=int,
                      help="the first N captions of each image that has N (default: each "
                           "image's captions but its last, which is held out)")
    refs.add_argument("--images-of", type=Path, metavar="COCO_FILE",
                      help="only the images of this COCO file (a split)")


def run(args: argparse.Namespace, session: Session) -> str:
    from capeval.server.services import admin, campaigns
    from capeval.server.services import campaign_references as refs

    if args.action == "create":
        instructions = (args.instructions.read_text(encoding="utf-8") if args.instructions
                        else caption_rules.INSTRUCTIONS)
        campaigns.create_campaign(session, args.slug, args.title,
                                  captions_per_image=args.captions_per_image,
                                  min_words=args.min_words,
                                  lease_seconds=round(args.lease_minutes * 60),
                                  instructions=instructions)
        return f"created campaign {args.slug} ({args.captions_per_image} captions per image)"
    campaign = campaigns.get_campaign(session, args.slug)
    if args.action == "images":
        added = []
        for path in args.paths:
            if path.is_dir():
                added += campaigns.add_folder(session, campaign, path)
            elif path.is_file():
                added += campaigns.add_images(session, campaign, [campaigns.NewImage(
                    path.name, data=path.read_bytes())])
            else:
                raise campaigns.CampaignError(f"{path}: no such file or folder")
        return f"added {len(added):,} images to {args.slug}"
    if args.action == "invite":
        tokens = [campaigns.invite(session, campaign, name) for name in args.names]
        return "\n".join(f"{name}\t{token}\t{args.server.rstrip('/')}/annotate/start?"
                         f"invitation={token}"
                         for name, token in zip(args.names, tokens, strict=True))
    if args.action == "progress":
        return _progress_text(campaigns.progress(session, campaign), campaign)
    if args.action == "export":
        exported = refs.export_annotations(session, campaign, _image_ids(args.images_of))
        args.output.write_text(json.dumps(exported), encoding="utf-8")
        return f"wrote {args.output}"
    if args.action == "import":
        n = refs.import_captions(session, campaign, args.annotations, args.held_out)
        return f"imported {n:,} captions into {args.slug}"
    split = admin.get_split(session, admin.get_challenge(session, args.challenge), args.split)
    rs = refs.reference_set_from_campaign(session, split, args.name, campaign,
                                          args.refs_per_image, _image_ids(args.images_of))
    human = (", human baseline CIDEr-D {:.3f}".format(rs.human_scores["CIDEr"])
             if rs.human_scores else ", no human baseline (no caption left to hold out)")
    return (f"made {args.name} of {args.challenge}/{args.split} from {args.slug}: "
            f"{rs.num_images:,} image{'s' if rs.num_images != 1 else ''}{human}")


def _image_ids(path: Path | None) -> list[int] | None:
    """The image ids of a COCO file: its `images` (annotations) or its entries (results)."""
    if path is None:
        return None
    from capeval.server.services.campaigns import CampaignError

    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        raise CampaignError(f"{path}: cannot read it as JSON ({error})") from None
    items = data.get("images") if isinstance(data, dict) else data
    if not isinstance(items, list) or not all(
            isinstance(x, dict) and isinstance(x.get("id", x.get("image_id")), int)
            for x in items):
        raise CampaignError(f"{path}: expected a COCO file with an images list (or a "
                            f"results list) of integer ids")
    return [x.get("id", x.get("image_id")) for x in items]


def _progress_text(p, campaign) -> str:
    lines = [f"{campaign.slug}: {p.captions:,} of {p.slots:,} captions ({p.fraction:.0%}), "
             f"{p.complete_images:,} of {p.images:,} images complete"]
    lines += [f"  {name}: {n:,}" for name, n in p.per_annotator.items()]
    if p.lengths:
        top = max(p.lengths.values())
        lines.append("words per caption:")
        lines += [f"  {k:3d} {'#' * max(1, round(40 * v / top))} {v:,}"
                  for k, v in sorted(p.lengths.items())]
    lines.append(f"flagged for review: {len(p.flagged):,}")
    return "\n".join(lines)
