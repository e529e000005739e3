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
import re
import zipfile
import zlib

from capeval.server.services.submissions import MAX_UPLOAD_BYTES, SubmissionRefused

#: captions_<split>_<method>_results.json, as on the COCO evaluation server.
RESULTS_NAME = re.compile(r"^captions_(?P<split>[A-Za-z0-9]+)_(?P<method>[\w.-]+)_results\.json$")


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
