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

# Characters capeval maps to a space. All but \x85 make the official tokenizer emit extra
# lines (and so shift every later caption onto the wrong image); \x85 it reads as an
# ellipsis, which the wrapper drops, so a space gives the same tokens. The oracle gets the
# same spaces, or its answer for everything after them would be meaningless.
LINE_BREAKING = "\r\x0b\x0c\u2028\u2029\x85"


def java_available() -> bool:
    return shutil.which("java") is not None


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
    # The jar writes one line per input line, joined by "\n" (no newline after the last
    # one when the input has none); tolerate a trailing newline all the same.
    n = len(text_lines)
    return len(out) == n or (len(out) == n + 1 and out[-1] == "")


def raw_lines(text_lines: list[str], *, locate: bool = True) -> list[str]:
    """Raw jar output, exactly one line per input line, or RuntimeError.

    On a mismatch with ``locate`` (the default), the input is bisected (more JVM runs) to
    name the lines that break the alignment.
    """
    out = _run_jar(text_lines)
    if _lines_up(text_lines, out):
        return [*out, ""][: len(text_lines)]
    culprits = _locate(text_lines, [64]) if locate else []
    raise RuntimeError(
        f"official tokenizer returned {len(out)} lines for {len(text_lines)}; "
        f"lines that do not map to one line: {culprits[:20]!r}"
    )


def _locate(text_lines: list[str], budget: list[int]) -> list[str]:
    """Lines that break the alignment, by bisection, within ``budget[0]`` JVM runs."""
    if not text_lines or budget[0] <= 0:
        return []
    budget[0] -= 1
    if _lines_up(text_lines, _run_jar(text_lines)):
        return []
    if len(text_lines) == 1:
        return list(text_lines)
    mid = len(text_lines) // 2
    return _locate(text_lines[:mid], budget) + _locate(text_lines[mid:], budget)


def strip_punctuation(line: str) -> str:
    """pycocoevalcap's wrapper on one output line of the jar."""
    return " ".join(w for w in line.rstrip().split(" ") if w not in PUNCTUATIONS)


def official_tokenize(captions: list[str]) -> list[str]:
    """What pycocoevalcap's PTBTokenizer wrapper returns for each caption, in order.

    Captions are prepared as the wrapper does (``\\n`` replaced by a space), except that
    the line-breaking characters above also become spaces, as capeval documents. One JVM
    run; raises if the jar's output does not map one line to one caption.

    The jar's lookahead crosses lines (a caption's last token can depend on the first
    word of the next caption), so tokenize references and results in separate calls, in
    image order, as the official wrapper does.
    """
    return [strip_punctuation(line) for line in raw_lines([prepare(c) for c in captions])]


# A plain lowercase line after every segment of a batch: the jar's lookahead reads across
# lines (a caption's last token can depend on the first word of the next caption), so
# segments are fenced off to see the same neighbour wherever they sit in a batch.
SEGMENT_FENCE = "fence"


def fence_segments(segments: dict[str, list[str]]) -> tuple[list[str], dict[str, slice]]:
    """One flat batch of all segments, each followed by ``SEGMENT_FENCE``, and their slices.

    Tokenize the flat batch (ours and the official, same list), then cut each segment's
    answers out with its slice.
    """
    batch: list[str] = []
    where: dict[str, slice] = {}
    for name, captions in segments.items():
        where[name] = slice(len(batch), len(batch) + len(captions))
        batch.extend(captions)
        batch.append(SEGMENT_FENCE)
    return batch, where


def official_scores(gts: dict, res: dict, metrics=("bleu", "meteor", "rouge", "cider")) -> dict:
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
    if "meteor" in metrics:
        from pycocoevalcap.meteor.meteor import Meteor

        score, scores = Meteor().compute_score(gts, res)  # the jar through the wrapper
        out["METEOR"] = (score, list(scores))
    if "rouge" in metrics:
        score, scores = Rouge().compute_score(gts, res)
        out["ROUGE_L"] = (score, list(scores))
    if "cider" in metrics:
        score, scores = Cider().compute_score(gts, res)
        out["CIDEr"] = (score, list(scores))
    if "spice" in metrics:
        out["SPICE"] = official_spice(gts, res)
    return out


SPICE_DIR = OFFICIAL_DIR / "spice"


def official_spice(gts: dict, res: dict) -> tuple[float, list[dict]]:
    """pycocoevalcap's own `Spice().compute_score` on tokenized captions: (corpus, each
    image's category dict, in `gts` key order).

    Set up as a user of pycocoevalcap on today's Java would: the CoreNLP 3.6.0 jars put
    where its downloader would put them (its lib/, linked from capeval's fetched copies,
    as its web download is gone), the jar's packages opened and, on Java 15+, the
    standalone Nashorn added, both through JDK_JAVA_OPTIONS (its `java -jar` takes no
    class path). Its parse cache (the package's cache/) is linked to capeval's, so that
    each caption is parsed once whichever side meets it first; a caption tokenized
    differently is a different cache entry, parsed anew.
    """
    from pycocoevalcap.spice.spice import Spice

    from capeval.spice_resources import JARS, Java, SpiceResources, parse_cache_directory

    java = Java.find()
    found = SpiceResources.find(SPICE_DIR)
    for jar in JARS:
        link = SPICE_DIR / "lib" / jar.name
        if not jar.javascript and not link.exists() and jar.name in found.jars:
            link.symlink_to(found.jars[jar.name])
    cache = SPICE_DIR / "cache"
    if not cache.exists():
        parse_cache_directory().mkdir(parents=True, exist_ok=True)
        cache.symlink_to(parse_cache_directory(), target_is_directory=True)
    options = java.flags()
    if java.major >= 15:
        modules = [str(found.jars[j.name]) for j in JARS if j.javascript]
        options += ["--module-path", os.pathsep.join(modules),
                    "--add-modules", "org.openjdk.nashorn"]
    before = os.environ.get("JDK_JAVA_OPTIONS")
    os.environ["JDK_JAVA_OPTIONS"] = " ".join(options)
    try:
        score, per_sorted_image = Spice().compute_score(gts, res)
    finally:
        if before is None:
            del os.environ["JDK_JAVA_OPTIONS"]
        else:
            os.environ["JDK_JAVA_OPTIONS"] = before
    by_id = dict(zip(sorted(gts), per_sorted_image, strict=True))
    return score, [by_id[i] for i in gts]


METEOR_JAR = OFFICIAL_DIR / "meteor" / "meteor-1.5.jar"
METEOR_ORACLE = Path(__file__).resolve().parent / "oracle" / "MeteorOracle.java"


def meteor_jar_lines(mode: str, lines: list[str]) -> list[str]:
    """Our MeteorOracle.java run on the official jar: one answer per line of `lines`
    ("stem": the jar's English stem of a word; "norm": its -norm normalisation)."""
    if any("\n" in line or "\r" in line for line in lines):
        raise ValueError("one item per line: no line breaks inside an item")
    out = subprocess.run(
        ["java", "-Xmx1G", "-cp", str(METEOR_JAR), str(METEOR_ORACLE), mode],
        input="".join(line + "\n" for line in lines).encode(), check=True,
        capture_output=True, env={**os.environ, "LC_ALL": "C.UTF-8"}).stdout.decode()
    answers = out.split("\n")[:-1]
    if len(answers) != len(lines):
        raise RuntimeError(f"the oracle answered {len(answers)} lines for {len(lines)}")
    return answers


def meteor_jar_text(name: str) -> str:
    """A resource file inside the jar, e.g. "function/english.words"."""
    import zipfile

    with zipfile.ZipFile(METEOR_JAR) as jar:
        return jar.read(name).decode("utf-8")


def meteor_wordnet_vocabulary() -> list[str]:
    """Every word of the WordNet files inside the jar: the synonym sets' words and both
    columns of the morphological exceptions."""
    synsets = meteor_jar_text("synonym/english.synsets").split("\n")
    exceptions = meteor_jar_text("synonym/english.exceptions").split("\n")
    words = set(synsets[0::2]) | set(exceptions)
    words.discard("")
    return sorted(words)


def meteor_jar_stats(hypotheses: list[str], references: list[list[str]],
                     modules: str = "exact stem synonym paraphrase") -> list[list[float]]:
    """The jar's 23 statistics per segment, through its -stdio protocol as pycocoevalcap
    drives it (one `SCORE ||| ref ||| ... ||| hyp` line per image), with `modules` only
    (their default English weights)."""
    weights = {"exact": "1.0", "stem": "0.6", "synonym": "0.8", "paraphrase": "0.6"}
    names = modules.split()
    lines = ["SCORE ||| " + " ||| ".join([*refs, hyp]) for hyp, refs in
             zip(hypotheses, references, strict=True)]
    if any("\n" in line for line in lines):
        raise ValueError("no line breaks inside captions")
    out = subprocess.run(
        ["java", "-Xmx2G", "-jar", str(METEOR_JAR), "-", "-", "-stdio", "-l", "en", "-norm",
         "-m", " ".join(names), "-w", " ".join(weights[n] for n in names)],
        input="".join(line + "\n" for line in lines).encode(), capture_output=True,
        check=True, cwd=METEOR_JAR.parent, env={**os.environ, "LC_ALL": "C.UTF-8"},
    ).stdout.decode()
    answers = out.split("\n")[:-1]
    if len(answers) != len(lines):
        raise RuntimeError(f"the jar answered {len(answers)} lines for {len(lines)}")
    return [[float(x) for x in answer.split()] for answer in answers]
