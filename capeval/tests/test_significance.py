"""Bootstrap intervals and the paired test against a plain numpy implementation of the
same resampling (bootstrap_reference.py: the random stream of capeval-core's `bootstrap`
module redrawn in numpy, the corpus scores recomputed from the drawn images).
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest
from bootstrap_reference import (
    draws,
    reference_interval,
    reference_p_value,
    reference_resamples,
)

import capeval
from capeval import significance

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"


def perturbed(results: list[dict], seed: int = 0) -> list[dict]:
    """A second system: fakecap with a third of its captions cut short or shuffled."""
    rng = random.Random(seed)
    out = []
    for r in results:
        words = r["caption"].split()
        if rng.random() < 0.35 and len(words) > 3:
            words = words[:-2] if rng.random() < 0.5 else rng.sample(words, len(words))
        out.append({"image_id": r["image_id"], "caption": " ".join(words)})
    return out


@pytest.fixture(scope="module")
def reports(meteor):
    references = capeval.load_references(REFS)
    original = json.loads(RESULTS.read_text())
    return {
        "fakecap": capeval.evaluate(references, original),
        "perturbed": capeval.evaluate(references, perturbed(original)),
    }


def test_intervals_and_p_values_equal_a_numpy_implementation_of_the_same_resampling(reports):
    resamples, seed = 400, 2024
    comparison = significance.paired_bootstrap(reports, resamples=resamples, seed=seed)
    idx = draws(seed, resamples, len(reports["fakecap"].image_ids))
    expected = {name: reference_resamples(r, idx) for name, r in reports.items()}
    assert set(comparison.keys) == set(expected["fakecap"]) and len(comparison.keys) == 7
    for name in reports:
        for key in comparison.keys:
            got = comparison.estimates[name][key]
            mean, lower, upper = reference_interval(expected[name][key])
            assert (got.mean, got.lower, got.upper) == pytest.approx(
                (mean, lower, upper), rel=1e-12, abs=1e-15), (name, key)
            assert got.score == reports[name].scores[key]
            assert got.lower <= got.score <= got.upper or key.startswith("Bleu"), (name, key)
    for key in comparison.keys:
        observed = reports["perturbed"].scores[key] - reports["fakecap"].scores[key]
        difference = comparison.differences["perturbed"][key]
        assert difference.delta == observed
        assert difference.p_value == pytest.approx(reference_p_value(
            expected["perturbed"][key], expected["fakecap"][key], observed), rel=1e-12), key


def test_the_perturbed_system_is_significantly_worse_on_every_metric(reports):
    comparison = significance.paired_bootstrap(reports, resamples=300, seed=1)
    for key, difference in comparison.differences["perturbed"].items():
        assert difference.delta < 0, key
        assert difference.significant, (key, difference)


def test_the_same_seed_gives_the_same_intervals_and_another_seed_others(reports):
    report = reports["fakecap"]
    a = significance.confidence_intervals(report, resamples=200, seed=5)
    b = significance.confidence_intervals(report, resamples=200, seed=5)
    c = significance.confidence_intervals(report, resamples=200, seed=6)
    assert a == b
    assert a["CIDEr"] != c["CIDEr"]


def test_a_system_against_itself_has_no_difference_and_p_value_one(reports):
    comparison = significance.paired_bootstrap(
        {"a": reports["fakecap"], "b": reports["fakecap"]}, resamples=100, seed=3)
    for difference in comparison.differences["b"].values():
        assert difference.delta == 0.0 and difference.p_value == 1.0


def test_systems_on_different_images_are_refused(reports):
    references = capeval.load_references(REFS)
    results = json.loads(RESULTS.read_text())[:500]
    partial = capeval.evaluate(references, results, ["bleu"], allow_missing=True)
    full = capeval.evaluate(references, json.loads(RESULTS.read_text()), ["bleu"])
    with pytest.raises(ValueError, match="same images"):
        significance.paired_bootstrap({"full": full, "partial": partial})
    with pytest.raises(ValueError, match="resamples"):
        significance.confidence_intervals(full, resamples=0)
    with pytest.raises(ValueError, match="seed"):
        significance.confidence_intervals(full, seed=-1)
