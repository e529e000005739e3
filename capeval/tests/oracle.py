"""The official COCO caption tools (pycocoevalcap 1.2 on Java), as an oracle for tests and benches.

Nothing here is part of capeval: it drives the official jar and scorers exactly as
pycocoevalcap's own wrapper does, so that differential tests compare us against the real thing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from pycocoevalcap.tokenizer import ptbtokenizer
from pycocoevalcap.tokenizer.ptbtokenizer import PUNCTUATIONS

# pycocoevalcap is a namespace package (no __init__.py), so locate it through a module.
OFFICIAL_DIR = Path(ptbtokenizer.__file__).parent.parent
CORENLP_JAR = OFFICIAL_DIR / "tokenizer" / "stanford-corenlp-3.4.1.jar"

# Characters that make the official tokenizer emit extra lines (and so shift every later
# caption onto the wrong image). capeval maps them to a space; the oracle must get the
# same spaces, or its answer for everything after them is meaningless.
LINE_BREAKING = "\r\x0b\x0c\u2028\u2029\x85"


def java_available() -> bool:
    return shutil.which("java") is not None


def raw_ptb_lines(text_lines: list[str]) -> list[str]:
    """Raw `PTBTokenizer -preserveLines -lowerCase` output, one line per input line."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "captions.txt"
        path.write_bytes("\n".join(text_lines).encode())
        out = subprocess.run(
            ["java", "-cp", str(CORENLP_JAR), "edu.stanford.nlp.process.PTBTokenizer",
             "-preserveLines", "-lowerCase", str(path)],
            check=True, capture_output=True, env={**os.environ, "LC_ALL": "C.UTF-8"},
        ).stdout.decode()
    lines = out.split("\n")
    # The jar ends its output with a newline; the wrapper zips and so ignores extra lines.
    if len(lines) < len(text_lines):
        raise RuntimeError(f"official tokenizer returned {len(lines)} lines for {len(text_lines)}")
    return lines[: len(text_lines)]


def official_tokenize(captions: list[str]) -> list[str]:
    """What pycocoevalcap's PTBTokenizer wrapper returns for each caption, in order.

    Captions are prepared as the wrapper does (only ``\\n`` replaced by a space), except
    that the line-breaking characters above also become spaces, as capeval documents.
    Raises if the jar's output does not line up with the input.
    """
    prepared = []
    for caption in captions:
        caption = caption.replace("\n", " ")
        for ch in LINE_BREAKING:
            caption = caption.replace(ch, " ")
        prepared.append(caption)
    lines = raw_ptb_lines(prepared)
    return [
        " ".join(w for w in line.rstrip().split(" ") if w not in PUNCTUATIONS) for line in lines
    ]


def official_scores(gts: dict, res: dict, metrics=("bleu", "rouge", "cider")) -> dict:
    """Corpus and per-image scores of the official scorers on already-tokenized captions.

    ``gts[img] = [ref, ...]`` and ``res[img] = [hyp]``, both tokenized, same key order.
    Returns {metric_name: (corpus, [per_image, ...])} with pycocoevalcap's metric names.
    """
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge

    out = {}
    if "bleu" in metrics:
        score, scores = Bleu(4).compute_score(gts, res, verbose=0)
        for n in range(4):
            out[f"Bleu_{n + 1}"] = (score[n], list(scores[n]))
    if "rouge" in metrics:
        score, scores = Rouge().compute_score(gts, res)
        out["ROUGE_L"] = (score, list(scores))
    if "cider" in metrics:
        score, scores = Cider().compute_score(gts, res)
        out["CIDEr"] = (score, list(scores))
    return out
