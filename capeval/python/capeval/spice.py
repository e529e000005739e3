"""SPICE 1.0 through the official jar, run as pycocoevalcap runs it, without its traps.

`Spice().score(references, hypotheses, image_ids)` tokenizes the captions as the official
evaluation does (PTB tokenizer, lowercased, punctuation removed: what COCOEvalCap hands
its Spice scorer), writes them to a temporary file, runs the jar once (`-subset -silent`,
the parse cache in the user cache directory) and reads back, per image, the F-score of
all tuples and of each category (Object, Attribute, Relation, Color, Count, Size), with
precision, recall and counts. The corpus SPICE is the numpy mean of the images' F-scores
in sorted image-id order, as pycocoevalcap computes it. What the jar needs, and how it is
found or fetched, is in `capeval.spice_resources`.

The jar parses every caption it has not seen (CoreNLP's dependency parser, on all cores):
about 6 minutes for the 6,000 captions of the 1,000-image fakecap sample on 2 cores, and
seconds when the parse cache has them.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import tempfile
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from capeval import _core
from capeval.metrics import Score
from capeval.spice_resources import (
    MAIN_CLASS,
    Java,
    SpiceResources,
    SpiceUnavailableError,
    parse_cache_directory,
)

#: The official wrapper's heap (`java -jar -Xmx8G`); `$CAPEVAL_SPICE_MEMORY` overrides it.
DEFAULT_MEMORY = "8G"
ENV_MEMORY = "CAPEVAL_SPICE_MEMORY"
#: The categories of the jar's per-image output, as it names them.
CATEGORIES = ("All", "Object", "Attribute", "Relation", "Cardinality", "Color", "Size")


class SpiceError(RuntimeError):
    """The jar ran and failed; the message holds the end of what it printed."""


@dataclass(frozen=True)
class SpiceScore(Score):
    """SPICE's result: `corpus["SPICE"]`, `per_image["SPICE"]` (each image's F-score of
    all tuples, NaN where the jar gives none), and each image's full breakdown as the
    official scorer returns it: `{category: {"pr", "re", "f", "fn", "numImages", "fp",
    "tp"}}` with NaN for the jar's nulls."""

    categories: list[dict[str, dict[str, float]]] = field(repr=False, kw_only=True)


def memory_bytes(memory: str) -> int:
    """`8G` / `8192m` / `8g` -> bytes (a Java `-Xmx` size)."""
    match = re.fullmatch(r"(\d+)([gGmMkK]?)", memory.strip())
    if match is None:
        raise ValueError(f"SPICE memory {memory!r}: write it as Java does, e.g. 8G or 6000M")
    scale = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30}[match.group(2).lower()]
    return int(match.group(1)) * scale


def _physical_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


class Spice:
    """SPICE by the official jar. `data`: where `spice-1.0.jar` is (see
    `capeval.spice_resources`); `memory`: the Java heap (default 8G, as the official);
    `cache_dir`: SPICE's parse cache (default: in the user cache directory). Raises
    `SpiceUnavailableError` at once when something it needs is missing."""

    name = "spice"
    keys = ("SPICE",)

    def __init__(self, data: str | os.PathLike[str] | None = None, *,
                 memory: str | None = None, cache_dir: str | os.PathLike[str] | None = None,
                 tokenize: bool = True) -> None:
        self.tokenize = tokenize
        self.memory = memory or os.environ.get(ENV_MEMORY) or DEFAULT_MEMORY
        heap = memory_bytes(self.memory)
        physical = _physical_memory()
        if physical is not None and heap > physical:
            raise SpiceUnavailableError(
                f"SPICE asks Java for a {self.memory} heap (-Xmx{self.memory}) and this "
                f"machine has {physical / (1 << 30):.1f} GiB. Fix: give a smaller heap "
                f"(--spice-memory 4G or {ENV_MEMORY}=4G; CoreNLP's parser needs about 3G), "
                "or leave SPICE out.")
        self.java = Java.find()
        self.resources = SpiceResources.find(data)
        self.classpath = self.resources.classpath(self.java)
        self.cache_dir = Path(cache_dir) if cache_dir else parse_cache_directory()

    @property
    def signature(self) -> str:
        return "spice:1.0,corenlp3.6.0"

    def score(self, references: Sequence[Sequence[str]], hypotheses: Sequence[str],
              image_ids: Sequence[int] | None = None,
              progress: Callable[[str], None] | None = None) -> SpiceScore:
        """SPICE of `hypotheses[i]` against `references[i]` (image ids `image_ids[i]`,
        default 0..n-1; the corpus mean is taken in sorted id order, as the official).
        `progress` gets the jar's progress lines."""
        ids = list(range(len(hypotheses))) if image_ids is None else list(image_ids)
        if not (len(ids) == len(references) == len(hypotheses)):
            raise ValueError("one hypothesis, one list of references and one id per image")
        if len(set(ids)) != len(ids):
            raise ValueError("image ids must be distinct")
        refs = [list(r) for r in references]
        hyps = list(hypotheses)
        if self.tokenize:
            refs, hyps = tokenized(refs, hyps)
        by_id = dict(zip(ids, zip(refs, hyps, strict=True), strict=True))
        order = sorted(ids)
        entries = [{"image_id": i, "test": by_id[i][1], "refs": by_id[i][0]} for i in order]
        output = self.run(entries, progress)
        categories = {item["image_id"]: {c: {k: _float(v) for k, v in s.items()}
                                         for c, s in item["scores"].items()}
                      for item in output}
        missing = [i for i in order if i not in categories]
        if missing:
            raise SpiceError(f"the SPICE jar returned no scores for images {missing[:5]}")
        f_sorted = [categories[i]["All"]["f"] for i in order]
        return SpiceScore(
            corpus={"SPICE": _core.numpy_mean(f_sorted)},
            per_image={"SPICE": [categories[i]["All"]["f"] for i in ids]},
            categories=[categories[i] for i in ids])

    def run(self, entries: list[dict[str, Any]],
            progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
        """The jar's output for `entries` (its input format: image_id, test, refs)."""
        try:
            self.cache_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise SpiceUnavailableError(
                f"cannot create SPICE's parse cache {self.cache_dir}: {error.strerror}. "
                "Fix: set CAPEVAL_CACHE_DIR to a writable directory.") from error
        with tempfile.TemporaryDirectory(prefix="capeval-spice-") as tmp:
            in_file, out_file = Path(tmp) / "input.json", Path(tmp) / "output.json"
            in_file.write_text(json.dumps(entries), encoding="utf-8")
            command = [str(self.java.executable), f"-Xmx{self.memory}", *self.java.flags(),
                       "-cp", self.classpath, MAIN_CLASS, str(in_file),
                       "-cache", str(self.cache_dir), "-out", str(out_file),
                       "-subset", "-silent"]
            tail = _run(command, progress)
            if not out_file.is_file():
                raise _failure(tail, self.memory)
            return json.loads(out_file.read_text(encoding="utf-8"))


def _run(command: list[str], progress: Callable[[str], None] | None) -> deque[str]:
    """Run the jar, passing its progress lines on; the last lines it printed."""
    tail: deque[str] = deque(maxlen=40)
    with subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, errors="replace") as process:
        assert process.stdout is not None
        for line in process.stdout:
            line = line.rstrip()
            tail.append(line)
            if progress and _is_progress(line):
                progress(line)
        code = process.wait()
    if code != 0:
        raise _failure(tail, command[1].removeprefix("-Xmx"))
    return tail


def _is_progress(line: str) -> bool:
    return line.startswith(("Parsing", "SPICE evaluation took", "Threads("))


def _failure(tail: deque[str], memory: str) -> Exception:
    text = "\n".join(tail)
    if "OutOfMemoryError" in text:
        return SpiceUnavailableError(
            f"SPICE ran out of Java heap (-Xmx{memory}). Fix: a larger heap "
            f"(--spice-memory 12G or {ENV_MEMORY}=12G), or score fewer images at once.")
    return SpiceError("the SPICE jar failed; its last lines:\n" + "\n".join(list(tail)[-12:]))


def _float(value: Any) -> float:
    """The official `float_convert`: numbers as floats, the jar's nulls as NaN."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def tokenized(references: list[list[str]], hypotheses: list[str]
              ) -> tuple[list[list[str]], list[str]]:
    """The captions as COCOEvalCap gives them to its scorers: PTB-tokenized, references
    as one batch image after image and the hypotheses as another (the lexer looks
    across captions)."""
    flat = iter(_core.tokenize([c for refs in references for c in refs]))
    refs = [[next(flat) for _ in r] for r in references]
    return refs, _core.tokenize(hypotheses)
