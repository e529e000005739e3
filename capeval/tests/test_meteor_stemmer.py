"""METEOR's stemmer against the official jar's: every word of its WordNet vocabulary."""

from __future__ import annotations

from capeval import _core


def test_the_recorded_stems_of_the_jar(official_outputs_dir):
    pairs = [line.split("\t") for line in
             (official_outputs_dir / "meteor_stems.tsv").read_text("utf-8").splitlines() if line]
    words = [w for w, _ in pairs]
    ours = _core.meteor_stem(words)
    wrong = [(w, s, o) for (w, s), o in zip(pairs, ours, strict=True) if s != o]
    assert len(pairs) > 150_000 and not wrong, wrong[:20]


def test_every_wordnet_word_of_the_jar_stems_as_the_jar_stems_it(java_available):
    from oracle import meteor_jar_lines, meteor_wordnet_vocabulary

    words = meteor_wordnet_vocabulary()
    official = meteor_jar_lines("stem", words)
    ours = _core.meteor_stem(words)
    wrong = [(w, s, o) for w, s, o in zip(words, official, ours, strict=True) if s != o]
    assert len(words) > 150_000 and not wrong, wrong[:20]
