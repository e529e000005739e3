"""METEOR's aligner and statistics against the official jar, module by module, on real
COCO captions tokenized as pycocoevalcap passes them to METEOR. (Scores on the full
val2014 corpora, against pycocoevalcap itself: test_metrics_differential.py.)"""

from __future__ import annotations

import json

import pytest

from capeval import _core


def _differences(official, ours, hyps):
    return [(i, hyps[i], o, u) for i, (o, u) in enumerate(zip(official, ours, strict=True))
            if o != u]


def _tokenized(refs_file, results_file) -> tuple[list[str], list[list[str]]]:
    """Hypotheses and references PTB-tokenized as pycocoevalcap passes them to METEOR,
    images in the order of the reference file (as pycocotools' loadRes keeps them)."""
    refs = json.loads(refs_file.read_text("utf-8"))
    results = {r["image_id"]: r["caption"] for r in json.loads(results_file.read_text())}
    by_image: dict[int, list[str]] = {}
    for a in refs["annotations"]:
        by_image.setdefault(a["image_id"], []).append(a["caption"])
    ids = [img["id"] for img in refs["images"] if img["id"] in results]
    hyps = _core.tokenize([results[i] for i in ids])
    flat = _core.tokenize([c for i in ids for c in by_image[i]])
    references, k = [], 0
    for i in ids:
        references.append(flat[k:k + len(by_image[i])])
        k += len(by_image[i])
    return hyps, references


@pytest.fixture(scope="module")
def fakecap(coco_data_dir) -> tuple[list[str], list[list[str]]]:
    """The fakecap sample (1,000 images) and its references."""
    return _tokenized(coco_data_dir / "captions_val2014.json",
                      coco_data_dir / "results_val2014_fakecap1000.json")


def test_exact_and_stem_statistics_equal_the_jars(java_available, meteor, fakecap):
    from oracle import meteor_jar_stats

    hyps, refs = fakecap
    official = meteor_jar_stats(hyps, refs, modules="exact stem")
    ours = meteor.scorer.segment_stats(hyps, refs, synonym=False, paraphrase=False)
    wrong = _differences(official, ours, hyps)
    assert not wrong, f"{len(wrong)} of {len(hyps)} segments differ, e.g. {wrong[:3]}"


def test_exact_stem_and_synonym_statistics_equal_the_jars(java_available, meteor, fakecap):
    from oracle import meteor_jar_stats

    hyps, refs = fakecap
    official = meteor_jar_stats(hyps, refs, modules="exact stem synonym")
    ours = meteor.scorer.segment_stats(hyps, refs, synonym=True, paraphrase=False)
    wrong = _differences(official, ours, hyps)
    assert not wrong, f"{len(wrong)} of {len(hyps)} segments differ, e.g. {wrong[:3]}"


@pytest.mark.slow
def test_all_modules_statistics_equal_the_jars(java_available, meteor, fakecap):
    from oracle import meteor_jar_stats

    hyps, refs = fakecap
    official = meteor_jar_stats(hyps, refs)
    ours = meteor.segment_statistics(refs, hyps)
    wrong = _differences(official, ours, hyps)
    assert not wrong, f"{len(wrong)} of {len(hyps)} segments differ, e.g. {wrong[:3]}"


def _official_meteor(hyps, refs):
    """pycocoevalcap's own Meteor (the jar through its wrapper) on the same tokens."""
    from pycocoevalcap.meteor.meteor import Meteor

    ids = list(range(len(hyps)))
    return Meteor().compute_score({i: refs[i] for i in ids}, {i: [hyps[i]] for i in ids})


def _ours(meteor, hyps, refs):
    """Our METEOR through pycocoevalcap's scorer interface, on the same tokens."""
    ids = list(range(len(hyps)))
    return meteor.compute_score({i: refs[i] for i in ids}, {i: [hyps[i]] for i in ids})


@pytest.mark.slow
def test_fakecap_corpus_and_per_image_meteor_equal_pycocoevalcaps(java_available, meteor,
                                                                  fakecap):
    hyps, refs = fakecap
    official, official_per_image = _official_meteor(hyps, refs)
    ours, per_image = _ours(meteor, hyps, refs)
    assert ours == official == pytest.approx(0.19525467177780284, abs=1e-15)
    assert per_image == pytest.approx(official_per_image, abs=1e-12)
