"""BLEU-1..4, METEOR, ROUGE-L and CIDEr-D against pycocoevalcap 1.2, on the real val2014
data (METEOR against the official jar through the official wrapper).

Two comparisons per data set:
- the metrics alone: both sides score the same captions tokenized by the official jar;
- end to end: `capeval.evaluate` on the files (our tokenizer) against the official
  tokenizer + scorers.
Every per-image value and every corpus value must agree to 1e-12.
"""

from __future__ import annotations

import pytest

import capeval
from capeval import io

TOLERANCE = 1e-12

DATASETS = {
    # name: (references file, results file, results cover only some images)
    "fakecap1000": ("captions_val2014.json", "results_val2014_fakecap1000.json", True),
    "heldout_human": ("captions_val2014_refs4.json", "results_val2014_heldout_human.json", False),
    "mismatched": ("captions_val2014.json", "results_val2014_mismatched.json", False),
}

# Published in ../shared/data/coco-val2014/README.md (official tool on these files).
PUBLISHED = {
    "fakecap1000": {
        "Bleu_1": 0.5793995754573356,
        "Bleu_2": 0.40439129741018104,
        "Bleu_3": 0.2785363856619147,
        "Bleu_4": 0.1908290437674253,
        "METEOR": 0.19525467177780284,
        "ROUGE_L": 0.39625269357570847,
        "CIDEr": 0.5997905185184199,
    },
    "heldout_human": {
        "Bleu_1": 0.6341694742504445,
        "Bleu_2": 0.4378707249510168,
        "Bleu_3": 0.293944177376005,
        "Bleu_4": 0.19541973880063193,
        "METEOR": 0.2433343519257528,
        "ROUGE_L": 0.47077825750623326,
        "CIDEr": 0.8663690563473037,
    },
}
PUBLISHED_BLEU_STATS = {
    "fakecap1000": (9893, 9855, (9893, 8893, 7893, 6893), (5732, 2510, 1043, 423)),
    "heldout_human": (
        423852, 407284, (423852, 383348, 342844, 302340), (268794, 115899, 45415, 17361)
    ),
}


def _params(names):
    return [
        pytest.param(n, marks=[] if n == "fakecap1000" else [pytest.mark.slow]) for n in names
    ]


@pytest.fixture(scope="module")
def official_runs(coco_data_dir, java_available):
    """Per data set: the matched ids, official tokens and official scores (cached)."""
    import oracle

    cache = {}

    def run(name):
        if name not in cache:
            refs_file, res_file, partial = DATASETS[name]
            refs = io.load_references(coco_data_dir / refs_file)
            res = io.load_results(coco_data_dir / res_file)
            ids = io.match(refs, res, allow_missing=partial)
            # Separate runs for references and results, in image order, as the official
            # wrapper does: the jar's lookahead crosses caption boundaries.
            it = iter(oracle.official_tokenize([c for i in ids for c in refs[i]]))
            gts = {i: [next(it) for _ in refs[i]] for i in ids}
            hyps = oracle.official_tokenize([res[i] for i in ids])
            hyp = {i: [h] for i, h in zip(ids, hyps, strict=True)}
            cache[name] = (ids, gts, hyp, oracle.official_scores(gts, hyp))
        return cache[name]

    return run


def _assert_close(ours, theirs, what):
    assert abs(ours - theirs) <= TOLERANCE, f"{what}: ours {ours!r} official {theirs!r}"


def _compare(report, ids, official_scores):
    for key, (corpus, per_image) in official_scores.items():
        _assert_close(report.scores[key], corpus, f"corpus {key}")
        bad = [
            (i, report.per_image[i][key], v)
            for i, v in zip(ids, per_image, strict=True)
            if abs(report.per_image[i][key] - v) > TOLERANCE
        ]
        assert not bad, f"{key}: {len(bad)} images differ, first {bad[:3]}"


@pytest.mark.parametrize("name", _params(DATASETS))
def test_metrics_match_official_on_official_tokens(name, official_runs):
    ids, gts, hyp, scores = official_runs(name)
    report = capeval.evaluate(gts, {i: h[0] for i, h in hyp.items()}, tokenize=False)
    assert list(report.image_ids) == ids
    _compare(report, ids, scores)


@pytest.mark.parametrize("name", _params(DATASETS))
def test_end_to_end_matches_official(name, official_runs, coco_data_dir):
    ids, _, _, scores = official_runs(name)
    refs_file, res_file, partial = DATASETS[name]
    report = capeval.evaluate(
        coco_data_dir / refs_file, coco_data_dir / res_file, allow_missing=partial
    )
    _compare(report, ids, scores)


@pytest.mark.parametrize("name", _params(PUBLISHED))
def test_published_numbers_reproduced(name, coco_data_dir):
    refs_file, res_file, partial = DATASETS[name]
    report = capeval.evaluate(
        coco_data_dir / refs_file, coco_data_dir / res_file, allow_missing=partial
    )
    for key, value in PUBLISHED[name].items():
        _assert_close(report.scores[key], value, key)
    s = report.bleu_statistics
    assert (s.testlen, s.reflen, s.guess, s.correct) == PUBLISHED_BLEU_STATS[name]
