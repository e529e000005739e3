"""SPICE against the official: pycocoevalcap 1.2's own Spice scorer running the jar (set
up as on today's Java, see `oracle.official_spice`) after the official Java tokenizer,
on the fakecap sample and on human captions; every image's every category must agree.

The jar parses each caption it has not seen (minutes for thousands of captions); the
oracle and capeval share one parse cache, so each caption is parsed once.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from prerequisites import missing

import capeval
from capeval.spice import Spice
from capeval.spice_resources import SpiceUnavailableError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"
#: Official COCOEvalCap on the fakecap sample against all val2014 references (issue 30).
FAKECAP_SPICE = 0.13290643572854896


@pytest.fixture(scope="module")
def spice(java_available) -> Spice:
    try:
        return Spice()
    except SpiceUnavailableError as error:
        missing(str(error))


def _official(references, results, ids):
    import oracle

    tokens = iter(oracle.official_tokenize([c for i in ids for c in references[i]]))
    gts = {i: [next(tokens) for _ in references[i]] for i in ids}
    hyps = oracle.official_tokenize([results[i] for i in ids])
    return oracle.official_spice(gts, {i: [h] for i, h in zip(ids, hyps, strict=True)})


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def _assert_equal_to_the_official(report: capeval.Report, official) -> None:
    corpus, per_image = official
    assert _same(report.scores["SPICE"], corpus), (report.scores["SPICE"], corpus)
    assert len(per_image) == len(report.image_ids)
    for image, ours, theirs in zip(report.image_ids, report.spice.categories, per_image,
                                   strict=True):
        assert ours.keys() == theirs.keys(), image
        for category, values in theirs.items():
            assert ours[category].keys() == values.keys(), (image, category)
            for name, value in values.items():
                assert _same(ours[category][name], value), (image, category, name)
        assert _same(report.per_image[image]["SPICE"], theirs["All"]["f"])


@pytest.mark.slow
def test_spice_of_the_fakecap_sample_equals_the_official(spice):
    references, results = capeval.load_references(REFS), capeval.load_results(RESULTS)
    report = capeval.evaluate(references, results, ["spice"], spice=spice)
    assert report.scores["SPICE"] == FAKECAP_SPICE
    _assert_equal_to_the_official(report, _official(references, results,
                                                    list(report.image_ids)))


@pytest.mark.slow
def test_spice_of_human_captions_equals_the_official(spice, coco_data_dir):
    """A second results file: 150 val2014 images' held-out human captions against their
    other four references."""
    references = capeval.load_references(coco_data_dir / "captions_val2014_refs4.json")
    results = capeval.load_results(coco_data_dir / "results_val2014_heldout_human.json")
    ids = [i for i in references if i in results][:150]
    report = capeval.evaluate({i: references[i] for i in ids}, {i: results[i] for i in ids},
                              ["bleu", "spice"], spice=spice)
    assert list(report.scores) == ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "SPICE"]
    _assert_equal_to_the_official(report, _official(references, results, ids))
