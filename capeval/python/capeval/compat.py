"""A drop-in for pycocoevalcap's `COCOEvalCap`, without Java.

    from pycocotools.coco import COCO
    from capeval.compat import COCOEvalCap      # was: from pycocoevalcap.eval import ...

    coco = COCO("captions_val2014.json")
    coco_res = coco.loadRes("results.json")
    coco_eval = COCOEvalCap(coco, coco_res)
    coco_eval.params["image_id"] = coco_res.getImgIds()
    coco_eval.evaluate()
    coco_eval.eval["CIDEr"], coco_eval.imgToEval[391895]["Bleu_4"]

The same names as the original (`params['image_id']`, `evaluate()`, `eval`, `evalImgs`,
`imgToEval`), the same numbers, and plain file paths work as well as pycocotools `COCO`
objects. METEOR is capeval's own (no Java; its resources come from an installed
pycocoevalcap or `CAPEVAL_METEOR_DATA`, see `capeval.Meteor`). Differences: SPICE is not
computed, bad input raises a `capeval.io.CaptionFileError` naming the problem instead
of an `AssertionError`, and nothing is written into the installed package.
"""

from __future__ import annotations

import os
from typing import Any

from capeval import io
from capeval.evaluation import evaluate

METHODS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L", "CIDEr")


class COCOEvalCap:
    """Evaluate `cocoRes` (results) against `coco` (references) like pycocoevalcap."""

    def __init__(self, coco: Any, cocoRes: Any, *, verbose: bool = True) -> None:
        self.coco = coco
        self.cocoRes = cocoRes
        self.verbose = verbose
        self._references = io.load_references(coco)
        self._results = io.load_results(_results_of(cocoRes))
        self.params: dict[str, list[int]] = {"image_id": list(self._references)}
        self.eval: dict[str, float] = {}
        self.imgToEval: dict[int, dict[str, Any]] = {}
        self.evalImgs: list[dict[str, Any]] = []

    def evaluate(self) -> None:
        """Score the images in `params['image_id']` and fill `eval`, `imgToEval`, `evalImgs`."""
        ids = list(self.params["image_id"])
        unknown = [i for i in ids if i not in self._references]
        if unknown:
            raise io.CaptionFileError(_name(self.coco, "<references>"), [io.Problem(
                "params['image_id']",
                f"{len(unknown)} image ids are not in the references (first: {unknown[:5]})",
                "set params['image_id'] to ids of the reference file, e.g. cocoRes.getImgIds()",
            )])
        references = {i: self._references[i] for i in dict.fromkeys(ids)}
        results = {i: c for i, c in self._results.items() if i in references}
        missing = [i for i in references if i not in results]
        if missing:
            raise io.CaptionFileError(_name(self.cocoRes, "<results>"), [io.Problem(
                "params['image_id']",
                f"{len(missing)} images have no result (first: {missing[:5]})",
                "set params['image_id'] = cocoRes.getImgIds() to score only images with results",
            )])
        if self.verbose:
            print("tokenization...")
            print("computing Bleu, METEOR, ROUGE_L, CIDEr scores...")
        report = evaluate(references, results)
        self.eval = {m: report.scores[m] for m in METHODS}
        self.imgToEval = {
            i: {"image_id": i, **{m: report.per_image[i][m] for m in METHODS}}
            for i in report.image_ids
        }
        self.evalImgs = list(self.imgToEval.values())
        if self.verbose:
            for m in METHODS:
                print(f"{m}: {self.eval[m]:0.3f}")


def _results_of(coco_res: Any) -> Any:
    """A results source from a pycocotools `loadRes` object, or the source itself."""
    dataset = getattr(coco_res, "dataset", None)
    if isinstance(dataset, dict) and "annotations" in dataset:
        return [{"image_id": a.get("image_id"), "caption": a.get("caption")}
                for a in dataset["annotations"]]
    return coco_res


def _name(source: Any, default: str) -> str:
    return os.fspath(source) if isinstance(source, str | os.PathLike) else default
