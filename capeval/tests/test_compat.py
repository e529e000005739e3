"""`capeval.compat.COCOEvalCap` as a pycocoevalcap user would call it."""

from __future__ import annotations

import contextlib
import io as stdio
import json
import os
from pathlib import Path

import pytest
from pycocotools.coco import COCO

import capeval
from capeval.compat import COCOEvalCap

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REFS = EXAMPLES / "captions_val2014_fakecap1000_refs.json"
RESULTS = EXAMPLES / "results_val2014_fakecap1000.json"


def _quiet(fn):
    with contextlib.redirect_stdout(stdio.StringIO()) as out:
        fn()
    return out.getvalue()


def test_drop_in_with_pycocotools_objects():
    coco = _quiet_load(REFS)
    coco_res = _quiet_call(lambda: coco.loadRes(str(RESULTS)))
    coco_eval = COCOEvalCap(coco, coco_res)
    coco_eval.params["image_id"] = coco_res.getImgIds()
    printed = _quiet(coco_eval.evaluate)
    assert "CIDEr: " in printed
    report = capeval.evaluate(REFS, RESULTS, coco_eval.metrics)
    assert coco_eval.eval == {k: report.scores[k] for k in coco_eval.eval}
    image = coco_res.getImgIds()[0]
    assert coco_eval.imgToEval[image]["image_id"] == image
    assert coco_eval.imgToEval[image]["Bleu_4"] == report.per_image[image]["Bleu_4"]
    assert len(coco_eval.evalImgs) == 1000


def test_drop_in_with_plain_paths_and_a_subset_of_images():
    coco_eval = COCOEvalCap(str(REFS), str(RESULTS), verbose=False)
    ids = coco_eval.params["image_id"][:50]
    coco_eval.params["image_id"] = ids
    coco_eval.evaluate()
    assert list(coco_eval.imgToEval) == ids


def test_missing_results_raise_a_clear_error():
    coco_eval = COCOEvalCap(str(REFS), [{"image_id": 262284, "caption": "a dog"}],
                            verbose=False)
    with pytest.raises(capeval.CaptionFileError, match=r"cocoRes\.getImgIds"):
        coco_eval.evaluate()


def _quiet_call(fn):
    with contextlib.redirect_stdout(stdio.StringIO()):
        return fn()


def _quiet_load(path):
    return _quiet_call(lambda: COCO(str(path)))


@pytest.mark.slow
def test_eval_dictionaries_equal_pycocoevalcaps(java_available):
    """COCOEvalCap's `eval` and `imgToEval` hold pycocoevalcap's numbers (its tokenizer
    and scorers run here on the same files; SPICE too where it can run, as under CI:
    per image, its breakdown by category)."""
    import oracle

    coco_eval = COCOEvalCap(str(REFS), str(RESULTS), verbose=False)
    coco_eval.evaluate()
    refs, results = capeval.load_references(REFS), capeval.load_results(RESULTS)
    ids = list(coco_eval.imgToEval)
    tokens = iter(oracle.official_tokenize([c for i in ids for c in refs[i]]))
    gts = {i: [next(tokens) for _ in refs[i]] for i in ids}
    res = dict(zip(ids, ([h] for h in oracle.official_tokenize([results[i] for i in ids])),
                   strict=True))
    with_spice = "spice" in coco_eval.metrics
    if os.environ.get("CI"):
        assert with_spice, "CI fetches SPICE's jars: COCOEvalCap should compute SPICE"
    metrics = ("bleu", "meteor", "rouge", "cider", *(["spice"] if with_spice else []))
    official = oracle.official_scores(gts, res, metrics)
    assert list(coco_eval.eval) == list(official)  # the same keys, in the same order
    for key, (corpus, per_image) in official.items():
        ours = [coco_eval.imgToEval[i][key] for i in ids]
        if key == "SPICE":  # dicts of categories, NaN where the jar gives null
            assert coco_eval.eval[key] == corpus
            assert json.dumps(ours) == json.dumps(per_image)
            continue
        assert coco_eval.eval[key] == pytest.approx(corpus, abs=1e-12), key
        assert ours == pytest.approx(per_image, abs=1e-12), key


def test_metrics_can_be_chosen_and_meteor_left_out(monkeypatch, tmp_path):
    """With METEOR's resources missing (an empty CAPEVAL_METEOR_DATA, as without the
    meteor extra) the other metrics still run, with the values of a full run."""
    full = COCOEvalCap(str(REFS), str(RESULTS), verbose=False)
    full.evaluate()
    monkeypatch.setenv("CAPEVAL_METEOR_DATA", str(tmp_path))
    chosen = COCOEvalCap(str(REFS), str(RESULTS), verbose=False,
                         metrics=("Bleu", "ROUGE_L", "CIDEr"))
    chosen.evaluate()
    keys = ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "ROUGE_L", "CIDEr"]
    assert list(chosen.eval) == keys
    assert chosen.eval == {k: full.eval[k] for k in keys}
    image = chosen.evalImgs[0]["image_id"]
    assert chosen.imgToEval[image] == {"image_id": image,
                                       **{k: full.imgToEval[image][k] for k in keys}}
    with pytest.raises(capeval.MeteorResourcesError):
        COCOEvalCap(str(REFS), str(RESULTS), verbose=False).evaluate()


def test_metric_names_of_either_library_are_accepted():
    for names in (["cider_d"], ["CIDEr"], ["cider"], "CIDEr"):
        coco_eval = COCOEvalCap(str(REFS), str(RESULTS), verbose=False, metrics=names)
        assert coco_eval.metrics == ["cider_d"]
    both = COCOEvalCap(str(REFS), str(RESULTS), verbose=False, metrics=["rouge-l", "Bleu_4"])
    assert both.metrics == ["bleu", "rouge_l"]  # report order, whatever order asked


@pytest.mark.parametrize(("metrics", "match"), [
    (["CIDEr", "WMD"], r"unknown metric 'WMD'; choose from Bleu, METEOR, ROUGE_L, CIDEr"),
    ([], "metrics is empty"),
])
def test_bad_metric_names_are_refused(metrics, match):
    with pytest.raises(ValueError, match=match):
        COCOEvalCap(str(REFS), str(RESULTS), verbose=False, metrics=metrics)


def test_a_bool_image_id_is_not_taken_for_image_1():
    coco_eval = COCOEvalCap(str(REFS), str(RESULTS), verbose=False, metrics=["bleu"])
    coco_eval.params["image_id"] = [coco_eval.params["image_id"][0], True]
    with pytest.raises(TypeError, match=r"params\['image_id'\]\[1\]: image id True is a bool"):
        coco_eval.evaluate()
