"""METEOR's -norm normaliser against the official jar's, on every COCO val2014 caption,
both as pycocoevalcap hands them to METEOR (PTB-tokenized, lower case, no punctuation)
and raw (punctuation, capitals, odd characters)."""

from __future__ import annotations

import json
import re

import pytest

from capeval import _core


def _prefixes() -> str:
    from oracle import meteor_jar_text

    return meteor_jar_text("nonbreaking/english.prefixes")


def _compare(lines: list[str]) -> None:
    from oracle import meteor_jar_lines

    official = meteor_jar_lines("norm", lines)
    ours = _core.meteor_normalise(lines, _prefixes())
    wrong = [(line, o, u) for line, o, u in zip(lines, official, ours, strict=True) if o != u]
    assert not wrong, f"{len(wrong)} of {len(lines)} differ, e.g. {wrong[:10]}"


@pytest.fixture(scope="module")
def val2014_captions(coco_data_dir) -> list[str]:
    data = json.loads((coco_data_dir / "captions_val2014.json").read_text("utf-8"))
    # One caption per line for the jar: line breaks inside a caption become spaces, as
    # the official tokenizer step does before METEOR ever sees them.
    return sorted({" ".join(a["caption"].splitlines()) for a in data["annotations"]})


@pytest.mark.slow
def test_val2014_captions_as_pycocoevalcap_passes_them(java_available, val2014_captions,
                                                       meteor):
    from oracle import meteor_jar_lines

    lines = sorted(set(_core.tokenize(val2014_captions)))
    _compare(lines)
    # The scorer skips the normaliser for lines of lower-case letters, digits and spaces
    # (nearly all tokenized captions): the jar leaves them as they are too.
    plain = [line for line in lines if re.fullmatch(r"[a-z0-9 ]*", line)]
    assert len(plain) > 0.95 * len(lines)
    assert meteor.scorer.prepare(plain) == meteor_jar_lines("norm", plain)


@pytest.mark.slow
def test_raw_val2014_captions(java_available, val2014_captions):
    _compare(val2014_captions)


def test_hand_picked_lines(java_available):
    _compare(["Mr. Smith met Dr. Who at 5 p.m. in the U.S.-based lab.",
              "No. 5 and No. five; pp. 12 and pp. twelve.", "wait... what?!", "e-mail -- it's",
              "``quoted'' ‘single’ “double” – dash", "the 1990's and rock 'n' roll",
              "a,b,c 1,000 1, 2 ,3", "ÀÉÎõü naïve café's", "end with dot.", ". leading",
              "tab\there", "multi....dots.. and . .", "'s 'tis o'clock y'all", "J.R.R. Tolkien"])


def test_hard_captions(java_available):
    """Quotes, dashes, brackets, abbreviations, currencies, emoji, controls: the
    tokenizer's hard corpus (without its line-breaking category: one line per item)."""
    from hard_captions import hard_captions

    lines = [caption for category, caption in hard_captions(12000)
             if category != "line_breaks"]
    _compare(lines)
