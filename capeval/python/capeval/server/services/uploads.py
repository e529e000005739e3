"""Unpacking an upload into one results file per split.

A team uploads either one COCO results JSON for one split, or one zip holding a file per
split named as COCO named them: ``captions_<split>_<method>_results.json`` (e.g.
``captions_val2014_fakecap_results.json``). Zips are read defensively: members must sit
at the top level with plain names (no directories, no ``..``, no absolute paths), and
the bytes actually decompressed are bounded, so a zip bomb stops at the limit whatever
its headers claim. Every problem is reported at once.
"""

from __future__ import annotations

import io as _io
import logging
import re
import zipfile
import zlib

from sqlalchemy.orm import Session

from capeval.server.auth import Principal
from capeval.server.models import Challenge, Submission, Team
from capeval.server.services.submissions import (
    MAX_CAPTION_CHARS,
    MAX_UPLOAD_BYTES,
    SubmissionRefused,
    Upload,
    receive,
)

#: captions_<split>_<method>_results.json, as on the COCO evaluation server.
RESULTS_NAME = re.compile(r"^captions_(?P<split>[A-Za-z0-9]+)_(?P<method>[\w.-]+)_results\.json$")

log = logging.getLogger(__name__)


def split_files(filename: str, data: bytes, *,
                max_bytes: int = MAX_UPLOAD_BYTES) -> dict[str, tuple[str, bytes]]:
    """{split name: (file name, bytes)} of an upload; a plain JSON file is returned under
    the split its COCO name gives, or under "" when the name does not follow the scheme
    (the caller then needs the split from elsewhere, e.g. the form)."""
    if not zipfile.is_zipfile(_io.BytesIO(data)):
        if filename.lower().endswith(".zip"):
            raise SubmissionRefused(422, [f"{filename}: not a readable zip file. Fix: "
                                          f"upload a zip made by a zip tool, or the JSON"])
        match = RESULTS_NAME.match(filename)
        return {match["split"] if match else "": (filename, data)}
    try:
        files, problems = _members(filename, data, max_bytes)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError) as error:
        raise SubmissionRefused(422, [f"{filename}: the zip is damaged ({error}). Fix: "
                                      f"zip the files again"]) from None
    if not files and not problems:
        problems.append(f"{filename}: the zip holds no results file. Fix: add "
                        f"captions_<split>_<method>_results.json files")
    if problems:
        raise SubmissionRefused(422, problems)
    return files


def _members(filename: str, data: bytes,
             max_bytes: int) -> tuple[dict[str, tuple[str, bytes]], list[str]]:
    problems: list[str] = []
    files: dict[str, tuple[str, bytes]] = {}
    budget = max_bytes
    with zipfile.ZipFile(_io.BytesIO(data)) as archive:
        for info in archive.infolist():
            name = info.filename
            if info.is_dir():
                continue
            if "/" in name or "\\" in name or name.startswith(".") or ":" in name:
                problems.append(f"{filename}: {name}: files must sit at the top level of "
                                f"the zip with plain names. Fix: zip the JSON files "
                                f"themselves, not a folder")
                continue
            match = RESULTS_NAME.match(name)
            if match is None:
                problems.append(f"{filename}: {name}: not named captions_<split>_<method>_"
                                f"results.json. Fix: rename it, e.g. "
                                f"captions_val2014_mymethod_results.json")
                continue
            split = match["split"]
            if split in files:
                problems.append(f"{filename}: {name}: a second file for {split} (the first "
                                f"is {files[split][0]}). Fix: keep one per split")
                continue
            content = _read_bounded(archive, info, budget)
            if content is None:
                raise SubmissionRefused(413, [
                    f"{filename}: {name}: unpacks to more than the limit of {max_bytes:,} "
                    f"bytes. Fix: upload the results files only"])
            budget -= len(content)
            files[split] = (name, content)
    return files, problems


def _read_bounded(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: int) -> bytes | None:
    """The member's bytes, or None as soon as more than `budget` come out."""
    if info.file_size > budget:
        return None
    chunks, total = [], 0
    with archive.open(info) as member:
        while chunk := member.read(min(1 << 20, budget - total + 1)):
            total += len(chunk)
            if total > budget:
                return None
            chunks.append(chunk)
    return b"".join(chunks)


def submit(session: Session, team: Team, challenge: Challenge, filename: str, data: bytes,
           *, split: str | None = None, method_name: str = "", description: str = "",
           paper_url: str | None = None,
           max_bytes: int = MAX_UPLOAD_BYTES,
           max_caption_chars: int = MAX_CAPTION_CHARS) -> list[Submission]:
    """Receive an upload (one results JSON, or a zip of one per split) as queued
    submissions, all of them or none: every file is checked and every problem reported
    before anything is stored. The caller commits, then enqueues their scoring jobs."""
    if len(data) > max_bytes:
        raise SubmissionRefused(413, [
            f"{filename}: {len(data):,} bytes is more than the limit of {max_bytes:,}. "
            f"Fix: upload the results files only, one caption per image"])
    check_description(method_name, description, paper_url)
    files = split_files(filename, data, max_bytes=max_bytes)
    splits = {s.name: s for s in challenge.splits}
    problems: list[str] = []
    if "" in files:  # a plain JSON whose name does not say its split
        if not split:
            raise SubmissionRefused(422, [
                f"{filename}: which split is this for? Fix: choose the split, or name the "
                f"file captions_<split>_<method>_results.json (splits: {', '.join(splits)})"])
        files = {split: files.pop("")}
    elif split and list(files) != [split]:
        problems.append(f"{filename}: holds results for {', '.join(files)}, but the split "
                        f"chosen is {split}. Fix: choose the split the file is named for")
    for name in files:
        if name not in splits:
            problems.append(f"{files[name][0]}: challenge {challenge.slug} has no split "
                            f"{name!r}. Fix: use one of {', '.join(splits)}")
    if problems:
        raise SubmissionRefused(422, problems)

    received: list[Submission] = []
    refusals: list[SubmissionRefused] = []
    for name, (member, content) in files.items():
        upload = Upload(member, content, method_name=method_name, description=description,
                        paper_url=paper_url)
        try:
            received.append(receive(session, team, splits[name], upload, max_bytes=max_bytes,
                                    max_caption_chars=max_caption_chars))
        except SubmissionRefused as refusal:  # the caller rolls back: nothing is stored
            refusals.append(refusal)
    if refusals:
        status = max(r.status for r in refusals)
        raise SubmissionRefused(status, [p for r in refusals for p in r.problems])
    return received


def check_description(method_name: str, description: str, paper_url: str | None) -> None:
    """Refuse (422) a method description the leaderboard could not show safely."""
    problems = []
    if len(method_name) > 200:
        problems.append("method name: at most 200 characters")
    if len(description) > 5000:
        problems.append("description: at most 5,000 characters")
    if paper_url:
        if len(paper_url) > 500:
            problems.append("paper link: at most 500 characters")
        if not re.match(r"^https?://[^\s]+$", paper_url):
            problems.append(f"paper link {paper_url[:80]!r}: not a web address. Fix: give "
                            f"an http:// or https:// link (e.g. https://arxiv.org/abs/...)")
    if problems:
        raise SubmissionRefused(422, problems)


def submit_and_enqueue(session: Session, principal: Principal, challenge: Challenge,
                       filename: str, data: bytes, *, settings, queue,
                       **fields) -> list[Submission]:
    """Receive an upload for the caller's team, commit, enqueue the scoring jobs on
    `queue` (the app's); returns the new submissions. Raises `SubmissionRefused`
    (nothing stored). `settings` bounds the upload (max_upload_bytes, max_caption_chars)."""
    team = session.get(Team, principal.team_id)
    try:
        subs = submit(session, team, challenge, filename or "results.json", data,
                      max_bytes=settings.max_upload_bytes,
                      max_caption_chars=settings.max_caption_chars, **fields)
        session.commit()
    except BaseException:
        session.rollback()
        raise
    ids = [sub.id for sub in subs]
    for submission_id in ids:
        queue.enqueue(submission_id)
    log.info("received submissions %s", ids,
             extra={"team": team.name, "challenge": challenge.slug, "submissions": ids})
    return subs
