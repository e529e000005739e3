"""Receiving a submission: size check, the library's validation, limits, then queued.

Nothing is stored unless the upload is valid and within the team's limits, so a refused
upload leaves no trace and does not count against them. Every problem of a bad file is
reported at once, with the messages of `capeval.io` (bad JSON, wrong types, duplicate
images, unknown image ids, images without a caption).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from datetime import timedelta

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from capeval import io
from capeval.server.models import (
    ReferenceSet,
    Split,
    Status,
    Submission,
    Team,
    pack_json,
    unpack_json,
    utcnow,
)

#: Default upload limit: a results file for the 40,775 test2014 images is ~4 MB.
MAX_UPLOAD_BYTES = 50 * 1024 * 1024
#: Default caption limit, in characters: COCO's human captions are under 300, and what
#: is far longer is a broken or hostile file whose scoring costs time and memory.
MAX_CAPTION_CHARS = 2_000
#: How many over-long captions a refusal names.
_LISTED = 5


class SubmissionRefused(ValueError):
    """An upload that is not stored. `problems` lists what is wrong, `status` is the HTTP
    status it maps to (413 too large, 422 invalid, 429 over a limit)."""

    def __init__(self, status: int, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.status = status
        self.problems = problems


@dataclass(frozen=True)
class Upload:
    filename: str
    data: bytes
    method_name: str = ""
    description: str = ""
    paper_url: str | None = None


def split_images(session: Session, split: Split) -> dict[int, None]:
    """The split's image ids (those of its largest reference set), in reference order.

    Kept in memory by the references' checksum, so an upload does not unpack the
    references (tens of MB for test2014) again."""
    largest = session.execute(
        select(ReferenceSet.id, ReferenceSet.checksum).where(ReferenceSet.split_id == split.id)
        .order_by(ReferenceSet.num_images.desc(), ReferenceSet.id).limit(1)).first()
    if largest is None:
        raise SubmissionRefused(409, [f"split {split.name} has no reference set yet: the "
                                      f"organisers have not opened it for submissions"])
    with _images_lock:
        images = _images.get(largest.checksum)
        if images is not None:
            _images.move_to_end(largest.checksum)
            return images
    blob = session.scalar(select(ReferenceSet.captions).where(ReferenceSet.id == largest.id))
    images = dict.fromkeys(int(i) for i in unpack_json(blob))
    with _images_lock:
        _images[largest.checksum] = images
        while len(_images) > _IMAGES_CACHED:
            _images.popitem(last=False)
    return images


_IMAGES_CACHED = 16
_images: OrderedDict[str, dict[int, None]] = OrderedDict()
_images_lock = threading.Lock()


def receive(session: Session, team: Team, split: Split, upload: Upload,
            max_bytes: int = MAX_UPLOAD_BYTES,
            max_caption_chars: int = MAX_CAPTION_CHARS) -> Submission:
    """Validate `upload` and store it as a queued submission (the caller enqueues its
    scoring job after committing). Raises `SubmissionRefused`."""
    if len(upload.data) > max_bytes:
        raise SubmissionRefused(413, [
            f"{upload.filename}: {len(upload.data):,} bytes is more than the limit of "
            f"{max_bytes:,}. Fix: upload the results of this split only, one caption per "
            f"image"])
    try:
        results = io.load_results(upload.data)
        io.match(split_images(session, split), results, references_source=split.name,
                 results_source=upload.filename)
    except io.CaptionFileError as error:
        source = upload.filename
        raise SubmissionRefused(422, [f"{source}: {p}" for p in error.problems]) from None
    _check_caption_lengths(upload.filename, results, max_caption_chars)

    # Write to the team's row before counting, so that concurrent uploads count each
    # other: on PostgreSQL the update locks the row until commit; on SQLite it opens the
    # write transaction (the driver begins one at the first write, and SQLite has one
    # writer at a time), so the counts below see every earlier upload.
    session.execute(update(Team).where(Team.id == team.id).values(name=Team.name))
    _check_limits(session, team, split)
    sub = Submission(team=team, split=split, filename=upload.filename,
                     results=pack_json([{"image_id": i, "caption": c}
                                        for i, c in results.items()]),
                     num_captions=len(results), method_name=upload.method_name,
                     description=upload.description, paper_url=upload.paper_url)
    session.add(sub)
    session.flush()
    sub.advance(Status.VALIDATED)
    sub.advance(Status.QUEUED)
    return sub


def _check_caption_lengths(filename: str, results: dict[int, str], limit: int) -> None:
    """Refuse captions over `limit` characters, naming their images."""
    long = [(i, len(c)) for i, c in results.items() if len(c) > limit]
    if not long:
        return
    problems = [f"{filename}: image_id {i}: the caption has {n:,} characters, more than the "
                f"limit of {limit:,}. Fix: submit one sentence per image"
                for i, n in long[:_LISTED]]
    if len(long) > _LISTED:
        problems.append(f"{filename}: ... and {len(long) - _LISTED} more captions over "
                        f"{limit:,} characters")
    raise SubmissionRefused(422, problems)


def _check_limits(session: Session, team: Team, split: Split) -> None:
    def count(since=None) -> int:
        query = select(func.count(Submission.id)).where(Submission.team_id == team.id,
                                                        Submission.split_id == split.id)
        if since is not None:
            query = query.where(Submission.created_at >= since)
        return session.scalar(query) or 0

    now = utcnow()
    midnight = now.replace(hour=0, minute=0, second=0, microsecond=0)
    if split.total_limit is not None and count() >= split.total_limit:
        raise SubmissionRefused(429, [
            f"team {team.name} has used all {split.total_limit} submissions to {split.name}"])
    if split.daily_limit is not None and count(midnight) >= split.daily_limit:
        reopens = (midnight + timedelta(days=1)).strftime("%Y-%m-%d %H:%M UTC")
        raise SubmissionRefused(429, [
            f"team {team.name} has made {split.daily_limit} submission"
            f"{'' if split.daily_limit == 1 else 's'} to {split.name} today; the next one "
            f"is possible from {reopens}"])
