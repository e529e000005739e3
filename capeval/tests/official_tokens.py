"""The official tokenizer as an oracle, with a strict check that its output lines up.

``oracle.official_tokenize`` only raises when the jar returns *fewer* lines than it was
given; a caption that makes the jar emit *more* lines would silently shift every later
answer. The differential tests compare tens of thousands of captions in one JVM run, so
they use ``official_tokenize`` from here, which prepares captions exactly as the oracle
does (``\\n`` and ``oracle.LINE_BREAKING`` become spaces) but also refuses extra lines and
names the captions that caused them.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

from oracle import CORENLP_JAR, LINE_BREAKING, PUNCTUATIONS

__all__ = ["LINE_BREAKING", "official_tokenize", "prepare", "raw_lines", "strip_punctuation"]


def prepare(caption: str) -> str:
    """The caption as the oracle hands it to the jar: line breaks of any kind become spaces."""
    caption = caption.replace("\n", " ")
    for ch in LINE_BREAKING:
        caption = caption.replace(ch, " ")
    return caption


def _run_jar(text_lines: list[str]) -> list[str]:
    """All output lines of `PTBTokenizer -preserveLines -lowerCase` on ``text_lines``."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "captions.txt"
        path.write_bytes("\n".join(text_lines).encode())
        out = subprocess.run(
            ["java", "-cp", str(CORENLP_JAR), "edu.stanford.nlp.process.PTBTokenizer",
             "-preserveLines", "-lowerCase", str(path)],
            check=True, capture_output=True, env={**os.environ, "LC_ALL": "C.UTF-8"},
        ).stdout.decode()
    return out.split("\n")


def _lines_up(text_lines: list[str], out: list[str]) -> bool:
    # The jar ends every non-empty output with a newline; a last line without tokens
    # (empty, blank, untokenizable) may leave no line at all, as in the wrapper's zip.
    n = len(text_lines)
    return (len(out) == n + 1 and out[-1] == "") or (len(out) == n and out[-1] == "")


def raw_lines(text_lines: list[str], *, locate: bool = True) -> list[str]:
    """Raw jar output, exactly one line per input line, or RuntimeError.

    On a mismatch with ``locate`` (the default), the input is bisected (more JVM runs) to
    name the lines that break the alignment.
    """
    out = _run_jar(text_lines)
    if _lines_up(text_lines, out):
        return (out + [""])[: len(text_lines)]
    culprits = _locate(text_lines) if locate else []
    raise RuntimeError(
        f"official tokenizer returned {len(out) - 1} lines for {len(text_lines)}; "
        f"lines that do not map to one line: {culprits[:20]!r}"
    )


def _locate(text_lines: list[str]) -> list[str]:
    if not text_lines:
        return []
    if _lines_up(text_lines, _run_jar(text_lines)):
        return []
    if len(text_lines) == 1:
        return list(text_lines)
    mid = len(text_lines) // 2
    return _locate(text_lines[:mid]) + _locate(text_lines[mid:])


def strip_punctuation(line: str) -> str:
    """pycocoevalcap's wrapper on one output line of the jar."""
    return " ".join(w for w in line.rstrip().split(" ") if w not in PUNCTUATIONS)


def official_tokenize(captions: list[str]) -> list[str]:
    """What pycocoevalcap's PTBTokenizer wrapper returns for each caption, in order.

    Same preparation and output as ``oracle.official_tokenize``, in one JVM run, but
    raises if the jar's output does not map one line to one caption.
    """
    return [strip_punctuation(line) for line in raw_lines([prepare(c) for c in captions])]
