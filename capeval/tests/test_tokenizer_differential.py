"""capeval.tokenize against the official tokenizer (pycocoevalcap 1.2 on Java), run live.

The official tool runs once per test module on one batch holding every caption the fast
tests need (the hard corpus, the three COCO results files, the shared edge cases, the
line-break captions); capeval tokenizes the very same batch, so both see each caption
with the same neighbours (the jar's lookahead crosses lines: see
docs/tokenizer-differences.md). The full val2014 references have a batch of their own and
run only with the slow tests.

Mismatches on the hard corpus must all be listed in data/tokenizer_known_differences.json
(regenerate it with report_tokenizer_differences.py); any new one fails, and so does a
listed one that has gone away.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hard_captions import LINE_BREAKING, hard_captions
from oracle import fence_segments, prepare

from capeval import tokenize

HERE = Path(__file__).parent
KNOWN_DIFFERENCES = HERE / "data" / "tokenizer_known_differences.json"
RESULTS_FILES = [
    "results_val2014_fakecap1000.json",
    "results_val2014_heldout_human.json",
    "results_val2014_mismatched.json",
]
HARD_CORPUS_SIZE = 24000
MIN_AGREEMENT = 0.999

# Every character the official tool breaks lines on, alone and in company, in the places
# that matter (between words with and without spaces, inside a word, at either end).
LINE_BREAK_CASES = [
    template.format(ch)
    for ch in [*LINE_BREAKING, "\n", "\r\n", "\n\r", "\r\r", "\u2028\u2029", "\x85\x85"]
    for template in ["a{}b", "a {} b", "{}a dog", "a dog{}", "{}", "a dog.{}The cat",
                     "Mr.{}Smith", "U.S.{}", "\"{}\"", "don't{}stop", "x.{}A dog"]
]


def _short(text: str, width: int = 300) -> str:
    return repr(text) if len(text) <= width else repr(text[:width]) + f"... ({len(text)} chars)"


def _mismatch_lines(rows, limit=25):
    return "\n".join(
        f"  {_short(caption)}\n    ours:     {_short(ours)}\n    official: {_short(official)}"
        for caption, ours, official in rows[:limit]
    )


def _assert_identical(captions, ours, official, what):
    assert len(ours) == len(captions), f"capeval returned {len(ours)} lines for {len(captions)}"
    bad = [(c, o, r) for c, o, r in zip(captions, ours, official, strict=True) if o != r]
    assert not bad, f"{len(bad)} of {len(captions)} {what} differ:\n{_mismatch_lines(bad)}"


def _load_results(path: Path) -> list[str]:
    return [r["caption"] for r in json.loads(path.read_text())]


@pytest.fixture(scope="module")
def hard_corpus() -> list[tuple[str, str]]:
    return hard_captions(HARD_CORPUS_SIZE)


def _optional(request, fixture: str):
    """A fixture's value, or None where it skips (locally; under CI it fails instead), so
    that a missing data folder skips only the tests that need it."""
    try:
        return request.getfixturevalue(fixture)
    except pytest.skip.Exception:
        return None


@pytest.fixture(scope="module")
def edge_cases(request) -> list[dict]:
    folder = _optional(request, "official_outputs_dir")
    if folder is None:
        return []
    text = (folder / "ptb_edge_cases.jsonl").read_text()
    return [json.loads(line) for line in text.split("\n") if line.strip()]


@pytest.fixture(scope="module")
def segments(hard_corpus, edge_cases, request) -> dict[str, list[str]]:
    out = {"hard": [c for _, c in hard_corpus],
           "edge": [r["caption"] for r in edge_cases],
           "line_breaks": LINE_BREAK_CASES}
    coco = _optional(request, "coco_data_dir")
    if coco is not None:
        for name in RESULTS_FILES:
            out[name] = _load_results(coco / name)
    return out


@pytest.fixture(scope="module")
def answers(segments, official) -> dict[str, tuple[list[str], list[str]]]:
    """segment -> (ours, official) for every caption of the module's one batch."""
    batch, where = fence_segments(segments)
    theirs = official(batch)
    ours = tokenize(batch)
    assert len(ours) == len(batch), f"capeval returned {len(ours)} lines for {len(batch)}"
    return {name: (ours[s], theirs[s]) for name, s in where.items()}


@pytest.mark.parametrize("name", RESULTS_FILES)
def test_results_files_identical(name, coco_data_dir, segments, answers):
    ours, official = answers[name]
    _assert_identical(segments[name], ours, official, f"captions of {name}")


def test_hard_corpus_agreement(hard_corpus, answers):
    ours, official = answers["hard"]
    assert len(ours) == len(hard_corpus)
    mismatches = [
        (cat, cap, o, r)
        for (cat, cap), o, r in zip(hard_corpus, ours, official, strict=True)
        if o != r
    ]
    known = {(d["caption"], d["ours"], d["official"]) for d in json.loads(
        KNOWN_DIFFERENCES.read_text())}
    seen = {(cap, o, r) for _, cap, o, r in mismatches}
    new = [(cap, o, r) for _, cap, o, r in mismatches if (cap, o, r) not in known]
    gone = sorted(known - seen)
    agreement = 1 - len(mismatches) / len(hard_corpus)

    assert not new, (
        f"{len(new)} differences from the official tokenizer not in {KNOWN_DIFFERENCES.name} "
        f"(fix them, or document them and rerun report_tokenizer_differences.py):\n"
        f"{_mismatch_lines(new)}"
    )
    assert not gone, (
        f"{len(gone)} listed differences no longer occur; rerun "
        f"report_tokenizer_differences.py to refresh {KNOWN_DIFFERENCES.name}:\n"
        f"{_mismatch_lines(gone)}"
    )
    assert agreement >= MIN_AGREEMENT, (
        f"agreement {agreement:.5%} on the hard corpus is below {MIN_AGREEMENT:.1%} "
        f"({len(mismatches)} of {len(hard_corpus)} differ)"
    )


def test_hard_corpus_covers_every_category(hard_corpus):
    # The corpus is only as good as its spread: every category, none starved.
    counts = {}
    for cat, _ in hard_corpus:
        counts[cat] = counts.get(cat, 0) + 1
    assert len(counts) >= 28, sorted(counts)
    assert min(counts.values()) >= 100, counts


def test_line_breaks_act_as_spaces(segments, answers):
    """Captions with \\r, \\x0b, \\x0c, \\x85, U+2028, U+2029 or \\n: our answer is the
    official one for the caption with those characters replaced by spaces (the official
    tool itself would emit extra lines and misalign every later caption)."""
    captions = segments["line_breaks"] + [
        c for c in segments["hard"] if any(ch in c for ch in LINE_BREAKING + "\n")
    ]
    assert len(captions) > len(LINE_BREAK_CASES) + 300  # the hard corpus holds its share
    n = len(LINE_BREAK_CASES)
    hard_ours, hard_official = answers["hard"]
    hard_index = {c: i for i, c in enumerate(segments["hard"])}
    ours = answers["line_breaks"][0] + [hard_ours[hard_index[c]] for c in captions[n:]]
    official = answers["line_breaks"][1] + [hard_official[hard_index[c]] for c in captions[n:]]
    _assert_identical(captions, ours, official, "line-break captions")
    # And capeval agrees with itself on the same list with the spaces put in by hand.
    _assert_identical(captions, tokenize(captions), tokenize([prepare(c) for c in captions]),
                      "line-break captions against their space-replaced selves")


def test_shared_edge_cases(official_outputs_dir, edge_cases, segments, answers):
    ours, official = answers["edge"]
    recorded = [(r["caption"], o, r["official"]) for r, o in zip(edge_cases, ours, strict=True)
                if r["official"] is not None]
    assert len(recorded) >= 100
    bad = [row for row in recorded if row[1] != row[2]]
    assert not bad, f"{len(bad)} recorded edge cases differ:\n{_mismatch_lines(bad)}"
    # Those recorded without an answer (marked as shifted) against the live tool.
    _assert_identical(segments["edge"], ours, official, "edge cases (live official)")


@pytest.fixture(scope="module")
def val2014_captions(coco_data_dir) -> list[str]:
    data = json.loads((coco_data_dir / "captions_val2014.json").read_text())
    return [a["caption"] for a in data["annotations"]]


@pytest.mark.slow
def test_val2014_references_identical(val2014_captions, official):
    assert len(val2014_captions) == 202654
    _assert_identical(val2014_captions, tokenize(val2014_captions), official(val2014_captions),
                      "val2014 reference captions")
