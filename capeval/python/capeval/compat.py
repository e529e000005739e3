"""Drop-ins for pycocoevalcap, without Java: `COCOEvalCap` and the scorer-level API.

    from pycocotools.coco import COCO
    from capeval.compat import COCOEvalCap      # was: from pycocoevalcap.eval import ...

    coco = COCO("captions_val2014.json")
    coco_res = coco.loadRes("results.json")
    coco_eval = COCOEvalCap(coco, coco_res)     # metrics=("Bleu", "ROUGE_L", "CIDEr") to choose
    coco_eval.params["image_id"] = coco_res.getImgIds()
    coco_eval.evaluate()
    coco_eval.eval["CIDEr"], coco_eval.imgToEval[391895]["Bleu_4"]

The same names as the original (`params['image_id']`, `evaluate()`, `eval`, `evalImgs`,
`imgToEval`), the same numbers, and plain file paths work as well as pycocotools `COCO`
objects. METEOR is capeval's own (no Java; its resources come from an installed
pycocoevalcap or `CAPEVAL_METEOR_DATA`, see `capeval.Meteor`); SPICE runs the official jar
(`capeval.spice`) and is computed by default where it can run. Differences: each image's
SPICE in `imgToEval` is its own (the official pairs them with other images unless the ids
are sorted), bad input raises a `capeval.io.CaptionFileError` naming the problem instead
of an `AssertionError`, and nothing is written into the installed package.

The scorer level, as most captioning code calls it, under pycocoevalcap's names:

    from capeval.compat import PTBTokenizer, Bleu, Meteor, Rouge, Cider

    gts = PTBTokenizer().tokenize({42: [{"caption": "A cat."}, ...], ...})
    res = PTBTokenizer().tokenize({42: [{"caption": "a cat on a mat"}], ...})
    for scorer, method in [(Bleu(4), ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4"]),
                           (Meteor(), "METEOR"), (Rouge(), "ROUGE_L"), (Cider(), "CIDEr")]:
        score, scores = scorer.compute_score(gts, res)

Each takes pycocoevalcap's arguments and returns its types: `Bleu` lists of floats,
`Meteor` a float and a list, `Rouge` and `Cider` a numpy float64 and a numpy array.
`CiderD(n=4, sigma=6.0, df="corpus" | table)` is the CIDEr-D of self-critical training
code (`res` a list of `{'image_id': ..., 'caption': [str]}`, document frequencies from
the batch or from a precomputed table; see `capeval.metrics.load_document_frequencies`).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from capeval import _core, io, metric_registry
from capeval import metrics as _metrics
from capeval import tokenize as _tokenize
from capeval.evaluation import evaluate

#: The official result keys, in report order.
METHODS: tuple[str, ...] = metric_registry.KEYS


def _label(metric: metric_registry.MetricInfo) -> str:
    """How pycocoevalcap users name a metric: its key, or for several keys (BLEU's) the
    name of its scorer."""
    return metric.keys[0] if len(metric.keys) == 1 else metric.scorer


#: What `COCOEvalCap(metrics=...)` accepts (case and "-" / "_" aside): capeval's metric
#: names, pycocoevalcap's scorer names and the official keys; each to capeval's name.
METRIC_NAMES: dict[str, str] = {
    alias.lower(): m.name
    for m in metric_registry.METRICS
    for alias in (m.name, m.scorer, *m.keys)
}



class COCOEvalCap:
    """Evaluate `cocoRes` (results) against `coco` (references) like pycocoevalcap.

    `metrics`: which to compute, e.g. `("Bleu", "ROUGE_L", "CIDEr")` (official keys,
    pycocoevalcap's method names or capeval's names; a Bleu name gives Bleu_1..Bleu_4).
    Default: all four, METEOR included, which needs its resources (`capeval[meteor]`).
    """

    def __init__(self, coco: Any, cocoRes: Any, *, verbose: bool = True,
                 metrics: Iterable[str] | None = None) -> None:
        self.coco = coco
        self.cocoRes = cocoRes
        self.verbose = verbose
        # The default is every metric the official computes that can run here; the Spice
        # found able to is the one that scores.
        self._spice = _spice_if_it_runs() if metrics is None else None
        self.metrics = _chosen_metrics(metrics, with_spice=self._spice is not None)
        self._references = io.load_references(coco)
        self._results = io.load_results(_results_of(cocoRes))
        self.params: dict[str, list[int]] = {"image_id": list(self._references)}
        self.eval: dict[str, float] = {}
        self.imgToEval: dict[int, dict[str, Any]] = {}
        self.evalImgs: list[dict[str, Any]] = []

    def evaluate(self) -> None:
        """Score the images in `params['image_id']` and fill `eval`, `imgToEval`, `evalImgs`."""
        ids = [io.check_image_id(i, f"params['image_id'][{k}]")
               for k, i in enumerate(self.params["image_id"])]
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
        keys = [k for name in self.metrics for k in metric_registry.info(name).keys]
        if self.verbose:
            print("tokenization...")
            print(f"computing {', '.join(_shown_names(self.metrics))} scores...")
        report = evaluate(references, results, self.metrics, spice=self._spice)
        self.eval = {m: report.scores[m] for m in keys}
        self.imgToEval = {
            i: {"image_id": i, **{m: report.per_image[i][m] for m in keys}}
            for i in report.image_ids
        }
        if report.spice is not None:  # per image, the official's breakdown by category
            for i, categories in zip(report.image_ids, report.spice.categories, strict=True):
                self.imgToEval[i]["SPICE"] = categories
        self.evalImgs = list(self.imgToEval.values())
        if self.verbose:
            for m in keys:
                print(f"{m}: {self.eval[m]:0.3f}")


def _chosen_metrics(names: Iterable[str] | None, with_spice: bool = False) -> list[str]:
    """capeval's metric names for `names`, in report order (for None: the core's, and
    SPICE `with_spice`, as the official evaluates them all)."""
    if names is None:
        return [*metric_registry.CORE_NAMES, *(["spice"] if with_spice else [])]
    if isinstance(names, str):
        names = [names]
    wanted = set()
    for name in names:
        key = str(name).strip().lower().replace("-", "_")
        if key not in METRIC_NAMES:
            raise ValueError(f"unknown metric {name!r}; choose from {_labels()} (or "
                             f"{', '.join(metric_registry.NAMES)})")
        wanted.add(METRIC_NAMES[key])
    if not wanted:
        raise ValueError(f"metrics is empty: choose at least one of {_labels()}")
    return [m for m in metric_registry.NAMES if m in wanted]


def _spice_if_it_runs() -> Any:
    """A `capeval.spice.Spice` when SPICE can run here, else None."""
    from capeval.spice import Spice
    from capeval.spice_resources import SpiceUnavailableError

    try:
        return Spice()
    except SpiceUnavailableError:
        return None


def _labels() -> str:
    return ", ".join(_label(m) for m in metric_registry.METRICS)


def _shown_names(metrics: Sequence[str]) -> list[str]:
    return [_label(metric_registry.info(m)) for m in metrics]


def _results_of(coco_res: Any) -> Any:
    """A results source from a pycocotools `loadRes` object, or the source itself."""
    dataset = getattr(coco_res, "dataset", None)
    if isinstance(dataset, dict) and "annotations" in dataset:
        return [{"image_id": a.get("image_id"), "caption": a.get("caption")}
                for a in dataset["annotations"]]
    return coco_res


def _name(source: Any, default: str) -> str:
    return os.fspath(source) if isinstance(source, str | os.PathLike) else default


# --------------------------------------------------------------------------------------
# The scorer level: pycocoevalcap.tokenizer / bleu / meteor / rouge / cider


class PTBTokenizer:
    """`pycocoevalcap.tokenizer.ptbtokenizer.PTBTokenizer`, without Java."""

    def tokenize(self, captions_for_image: Mapping[Any, Sequence[Mapping[str, Any]]],
                 ) -> dict[Any, list[str]]:
        """`{image: [{'caption': str, ...}, ...]}` -> `{image: [tokens, ...]}`, as the
        official wrapper returns it: keys in input order (an image without captions is
        left out), tokens lowercased and joined by spaces, punctuation removed. All
        captions are tokenized as one batch, in that order, as the official lexer reads
        them (a caption's last token can depend on the next caption)."""
        if not isinstance(captions_for_image, Mapping):
            raise TypeError(f"tokenize takes a dict of image -> [{{'caption': ...}}, ...], "
                            f"not {io.kind_of(captions_for_image)}")
        keys: list[Any] = []
        captions: list[str] = []
        for key, entries in captions_for_image.items():
            for caption in _captions_of(key, entries):
                keys.append(key)
                captions.append(caption.replace("\n", " "))
        out: dict[Any, list[str]] = {}
        for key, tokens in zip(keys, _tokenize(captions), strict=True):
            out.setdefault(key, []).append(tokens)
        return out


def _captions_of(key: Any, annotations: Any) -> list[str]:
    where = f"captions_for_image[{key!r}]"
    if isinstance(annotations, str | bytes | Mapping) or not isinstance(annotations, Iterable):
        raise TypeError(f"{where} is {io.kind_of(annotations)}, not a list of "
                        "{'caption': ...} dicts (e.g. coco.imgToAnns[image_id])")
    captions = []
    for j, annotation in enumerate(annotations):
        caption = annotation.get("caption") if isinstance(annotation, Mapping) else None
        if not isinstance(caption, str):
            got = (f"its 'caption' is {io.kind_of(caption)}" if isinstance(annotation, Mapping)
                   else f"it is {io.kind_of(annotation)}")
            raise TypeError(f"{where}[{j}] needs a str 'caption': {got}")
        captions.append(caption)
    return captions


def _pairs(gts: Any, res: Any) -> tuple[list[list[str]], list[str]]:
    """References and the hypothesis of each image, in `gts` key order, from
    pycocoevalcap's `gts = {image: [ref, ...]}`, `res = {image: [hyp]}` (tokenized)."""
    for name, value in (("gts", gts), ("res", res)):
        if not isinstance(value, Mapping):
            raise TypeError(f"{name} is {io.kind_of(value)}, not a dict of image -> "
                            "list of tokenized captions")
    if gts.keys() != res.keys():
        only_gts = [k for k in gts if k not in res]
        only_res = [k for k in res if k not in gts]
        raise ValueError(f"gts and res must have the same images: {len(only_gts)} only in gts "
                         f"(first: {only_gts[:3]}), {len(only_res)} only in res "
                         f"(first: {only_res[:3]})")
    if not gts:
        raise ValueError("gts and res are empty: there is nothing to score")
    references = [_metrics.checked_reference_list(f"gts[{k!r}]", gts[k]) for k in gts]
    hypotheses = [_hypothesis_of(f"res[{k!r}]", res[k]) for k in gts]
    return references, hypotheses


def _hypothesis_of(where: str, hyp: Any) -> str:
    if isinstance(hyp, str):
        raise TypeError(f"{where} is a str, not a list of one caption. Fix: wrap it in a "
                        f"list: [{hyp[:30]!r}]")
    if not isinstance(hyp, Sequence) or len(hyp) != 1:
        count = f"{len(hyp)} captions" if isinstance(hyp, Sequence) else io.kind_of(hyp)
        raise ValueError(f"{where} must be a list of exactly one caption, not {count}")
    if not isinstance(hyp[0], str):
        raise TypeError(f"{where}[0] is {io.kind_of(hyp[0])}, not a str caption")
    return hyp[0]


def _numpy() -> Any:
    try:
        import numpy
    except ImportError:
        raise ImportError("capeval.compat's Rouge, Cider and CiderD return numpy values, as "
                          "pycocoevalcap's do: pip install numpy") from None
    return numpy


def _check_n(n: int) -> None:
    if n != 4:
        raise ValueError(f"n={n}: capeval computes CIDEr-D over 1- to 4-grams (n=4, the "
                         "official setting) only")


class Bleu:
    """`pycocoevalcap.bleu.bleu.Bleu`: BLEU-1..n, n from 1 to 4."""

    def __init__(self, n: int = 4) -> None:
        if isinstance(n, bool) or n not in (1, 2, 3, 4):
            raise ValueError(f"n={n!r}: capeval computes BLEU-1 to BLEU-4 (n from 1 to 4)")
        self._n = n

    def compute_score(self, gts: Mapping[Any, Sequence[str]], res: Mapping[Any, Sequence[str]],
                      verbose: int = 1) -> tuple[list[float], list[list[float]]]:
        """(corpus BLEU-1..n, per-image BLEU-1..n: one list per order). With `verbose`
        the corpus statistics and length ratio are printed, as the official scorer does."""
        references, hypotheses = _pairs(gts, res)
        score = _metrics.Bleu(tokenize=False).score(references, hypotheses)
        if verbose > 0:
            self._print_totals(score.bleu_statistics)
        keys = _metrics.Bleu.keys[: self._n]
        return [score.corpus[k] for k in keys], [list(score.per_image[k]) for k in keys]

    def _print_totals(self, totals: _metrics.BleuStatistics) -> None:
        n = self._n
        print({"testlen": totals.testlen, "reflen": totals.reflen,
               "guess": list(totals.guess[:n]), "correct": list(totals.correct[:n])})
        # The official smoothing constants (bleu_scorer.py's tiny and small).
        print("ratio:", (totals.testlen + 1e-15) / (totals.reflen + 1e-9))

    def method(self) -> str:
        return "Bleu"


class Meteor:
    """`pycocoevalcap.meteor.meteor.Meteor`: METEOR 1.5, without Java (its resources come
    from an installed pycocoevalcap or `$CAPEVAL_METEOR_DATA`, see `capeval.Meteor`)."""

    def __init__(self) -> None:
        self._meteor = _metrics.Meteor(tokenize=False)

    def compute_score(self, gts: Mapping[Any, Sequence[str]],
                      res: Mapping[Any, Sequence[str]]) -> tuple[float, list[float]]:
        """(corpus METEOR from the summed statistics, per-image METEOR list)."""
        references, hypotheses = _pairs(gts, res)
        score = self._meteor.score(references, hypotheses)
        (key,) = self._meteor.keys
        return score.corpus[key], list(score.per_image[key])

    def method(self) -> str:
        return "METEOR"


class Rouge:
    """`pycocoevalcap.rouge.rouge.Rouge`: ROUGE-L, beta 1.2."""

    def __init__(self) -> None:
        self.beta = 1.2

    def compute_score(self, gts: Mapping[Any, Sequence[str]],
                      res: Mapping[Any, Sequence[str]]) -> tuple[Any, Any]:
        """(numpy mean of the per-image values, numpy array of them)."""
        np = _numpy()
        references, hypotheses = _pairs(gts, res)
        (key,) = _metrics.RougeL.keys
        scores = np.array(_metrics.RougeL(tokenize=False).score(references, hypotheses)
                          .per_image[key])
        return np.mean(scores), scores

    def method(self) -> str:
        return "Rouge"


def _cider_scores(references: list[list[str]], hypotheses: list[str], sigma: float,
                  frequencies: _metrics.DocumentFrequencies | None) -> tuple[Any, Any]:
    """CIDEr-D of each hypothesis against its references (document frequencies of these
    references, or the given table), and their numpy mean, as the official code returns."""
    np = _numpy()
    positions = list(range(len(references)))
    corpus = _core.CiderDCorpus(positions, references, False, float(sigma), frequencies)
    scores = np.array(corpus.score(positions, hypotheses))
    return np.mean(scores), scores


class Cider:
    """`pycocoevalcap.cider.cider.Cider`: CIDEr-D (reported as "CIDEr"), document
    frequencies from the references of the scored images."""

    def __init__(self, test: Any = None, refs: Any = None, n: int = 4,
                 sigma: float = 6.0) -> None:
        _check_n(n)
        self._n = n
        self._sigma = sigma

    def compute_score(self, gts: Mapping[Any, Sequence[str]],
                      res: Mapping[Any, Sequence[str]]) -> tuple[Any, Any]:
        """(numpy mean of the per-image values, numpy array of them)."""
        references, hypotheses = _pairs(gts, res)
        return _cider_scores(references, hypotheses, self._sigma, None)

    def method(self) -> str:
        return "CIDEr"


class CiderD:
    """The CIDEr-D of self-critical training code (pyciderevalcap's `CiderD` as
    ruotianluo/self-critical.pytorch uses it).

    `df="corpus"`: document frequencies of the references of each call, counting one
    document per entry of `res` (as that code does); else a precomputed table: a path to
    its pickle (`{'document_frequency': {ngram: count}, 'ref_len': images}`; a bare name
    such as "coco-train-idxs" is looked for as data/coco-train-idxs.p, as older versions
    did), the loaded dict, or `capeval.metrics.DocumentFrequencies`.
    """

    def __init__(self, n: int = 4, sigma: float = 6.0, df: Any = "corpus") -> None:
        _check_n(n)
        self._n = n
        self._sigma = sigma
        self._df = df
        self._frequencies = None if _metrics.uses_corpus_frequencies(df) else (
            _metrics.load_document_frequencies(_table_source(df)))

    def compute_score(self, gts: Mapping[Any, Sequence[str]],
                      res: Sequence[Mapping[str, Any]] | Mapping[Any, Sequence[str]],
                      ) -> tuple[Any, Any]:
        """`gts = {image_id: [ref, ...]}`, `res = [{'image_id': ..., 'caption': [hyp]}, ...]`
        (or pycocoevalcap's `{image_id: [hyp]}`): (numpy mean, numpy array in `res` order)."""
        references, hypotheses = self._entries(gts, res)
        return _cider_scores(references, hypotheses, self._sigma, self._frequencies)

    @staticmethod
    def _entries(gts: Any, res: Any) -> tuple[list[list[str]], list[str]]:
        if not isinstance(gts, Mapping):
            raise TypeError(f"gts is {io.kind_of(gts)}, not a dict of image_id -> list of "
                            "reference captions")
        if isinstance(res, Mapping):
            res = [{"image_id": k, "caption": v} for k, v in res.items()]
        if isinstance(res, str) or not isinstance(res, Iterable):
            raise TypeError(f"res is {io.kind_of(res)}, not a list of "
                            "{'image_id': ..., 'caption': [str]} dicts")
        references, hypotheses = [], []
        for k, entry in enumerate(res):
            if not isinstance(entry, Mapping) or "image_id" not in entry or "caption" not in entry:
                raise TypeError(f"res[{k}] must be a dict with 'image_id' and 'caption' "
                                f"(a list of one str), not {entry!r:.60}")
            image = entry["image_id"]
            if image not in gts:
                raise KeyError(f"res[{k}]: image_id {image!r} is not in gts")
            references.append(_metrics.checked_reference_list(f"gts[{image!r}]", gts[image]))
            hypotheses.append(_hypothesis_of(f"res[{k}]['caption']", entry["caption"]))
        if not hypotheses:
            raise ValueError("res is empty: there is nothing to score")
        return references, hypotheses

    def method(self) -> str:
        return "CIDEr-D"


def _table_source(df: Any) -> Any:
    """A table path as given, or data/<name>.p for a bare name (older pyciderevalcap)."""
    if isinstance(df, str) and not os.path.exists(df):
        legacy = os.path.join("data", df + ".p")
        if os.path.exists(legacy):
            return legacy
    return df


class Spice:
    """`pycocoevalcap.spice.spice.Spice`: the official jar (`capeval.spice`), set up for
    today's Java, its parse cache in the user cache directory instead of the package.
    Raises `capeval.spice_resources.SpiceUnavailableError` when it cannot run here."""

    def __init__(self, data: str | os.PathLike[str] | None = None, *,
                 memory: str | None = None) -> None:
        from capeval.spice import Spice as _Spice

        self._spice = _Spice(data, memory=memory, tokenize=False)

    def compute_score(self, gts: Mapping[Any, Sequence[str]],
                      res: Mapping[Any, Sequence[str]]) -> tuple[Any, list[dict[str, Any]]]:
        """`gts`/`res` as pycocoevalcap takes them (tokenized): (numpy mean of the
        images' F-scores, each image's `{category: {pr, re, f, fn, numImages, fp, tp}}`),
        images in sorted id order as the official returns them."""
        references, hypotheses = _pairs(gts, res)
        ids = list(gts)
        order = sorted(range(len(ids)), key=lambda k: ids[k])
        score = self._spice.score([references[k] for k in order],
                                  [hypotheses[k] for k in order], [ids[k] for k in order])
        return _numpy().float64(score.corpus["SPICE"]), score.categories

    def method(self) -> str:
        return "SPICE"
