"""Metric classes over the Rust core: `Bleu`, `Meteor`, `RougeL`, `CiderD`.

Each metric scores hypotheses against their references (`references[i]` is the list of
reference captions of `hypotheses[i]`) and returns a `Score`: corpus values and
per-image values under the official pycocoevalcap keys. Captions are PTB-tokenized first
unless the metric was made with `tokenize=False` (for captions already tokenized).
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar

from capeval import _core
from capeval.meteor_resources import MeteorResources, load_scorer


@dataclass(frozen=True)
class BleuStatistics:
    """BLEU's sufficient statistics: hypothesis length, effective reference length, and per
    n-gram order the hypothesis n-grams (`guess`) and clipped matches (`correct`)."""

    testlen: int
    reflen: int
    guess: tuple[int, ...]
    correct: tuple[int, ...]

    @classmethod
    def from_core(cls, raw: Mapping[str, Any]) -> BleuStatistics:
        return cls(raw["testlen"], raw["reflen"], tuple(raw["guess"]), tuple(raw["correct"]))


def per_image_statistics(columns: Mapping[str, Any]) -> list[BleuStatistics]:
    """Per-image `BleuStatistics` from the core's columns (testlen, reflen, guess[n], ...)."""
    guess = list(zip(*columns["guess"], strict=True))
    correct = list(zip(*columns["correct"], strict=True))
    return [
        BleuStatistics(t, r, g, c)
        for t, r, g, c in zip(columns["testlen"], columns["reflen"], guess, correct, strict=True)
    ]


@dataclass(frozen=True)
class Score:
    """One metric's result: corpus values and per-image values (in input order) by key."""

    corpus: dict[str, float]
    per_image: dict[str, list[float]]
    bleu_statistics: BleuStatistics | None = None
    #: The core's per-image BLEU statistics, as columns (see `per_image_bleu_statistics`).
    bleu_columns: Mapping[str, Any] | None = field(default=None, repr=False)

    @cached_property
    def per_image_bleu_statistics(self) -> list[BleuStatistics]:
        """BLEU statistics of each image, in input order (empty for other metrics)."""
        return per_image_statistics(self.bleu_columns) if self.bleu_columns else []


class Metric(ABC):
    """Base of the metrics: the core computes, the subclass names and unpacks."""

    #: Name the core and the `metrics=` arguments use.
    name: ClassVar[str]
    #: Official result keys, as pycocoevalcap reports them.
    keys: ClassVar[tuple[str, ...]]

    def __init__(self, *, tokenize: bool = True) -> None:
        self.tokenize = tokenize

    @property
    @abstractmethod
    def signature(self) -> str:
        """Short description of the metric's parameters, for the report signature."""

    @abstractmethod
    def _unpack(self, raw: Mapping[str, Any]) -> Score:
        """Turn the core's result for this metric into a `Score`."""

    def _core_options(self) -> dict[str, Any]:
        """Extra arguments of the core's `evaluate` this metric needs (its resources)."""
        return {}

    def score(self, references: Sequence[Sequence[str]], hypotheses: Sequence[str]) -> Score:
        """Score `hypotheses[i]` against `references[i]` for every i."""
        refs = [list(r) for r in references]
        raw = _core.evaluate(refs, list(hypotheses), [self.name], self.tokenize,
                             **self._core_options())
        return self._unpack(raw[self.name])

    def compute_score(
        self, gts: Mapping[Any, Sequence[str]], res: Mapping[Any, Sequence[str]]
    ) -> tuple[Any, Any]:
        """pycocoevalcap's scorer interface: `gts`/`res` map image ids to lists of already
        tokenized captions (one in `res`); returns (corpus score, per-image scores)."""
        ids = list(gts)
        if set(gts) != set(res):
            raise ValueError("gts and res must have the same image ids")
        for i in ids:
            if len(res[i]) != 1:
                raise ValueError(f"res[{i!r}] must hold exactly one caption, not {len(res[i])}")
            if len(gts[i]) == 0:
                raise ValueError(f"gts[{i!r}] has no reference captions")
        raw = _core.evaluate([list(gts[i]) for i in ids], [res[i][0] for i in ids], [self.name],
                             False, **self._core_options())
        result = self._unpack(raw[self.name])
        if len(self.keys) == 1:
            key = self.keys[0]
            return result.corpus[key], result.per_image[key]
        return ([result.corpus[k] for k in self.keys], [result.per_image[k] for k in self.keys])


class Bleu(Metric):
    """BLEU-1..n (Papineni et al. 2002) with the official "closest" reference length and
    smoothing constants; corpus BLEU comes from summed statistics, not from a mean."""

    name = "bleu"
    keys = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4")

    def __init__(self, n: int = 4, *, tokenize: bool = True) -> None:
        if n != 4:
            raise ValueError("Bleu supports n=4 (the official setting); read Bleu_1..Bleu_3 "
                             "off the same result")
        super().__init__(tokenize=tokenize)
        self.n = n

    @property
    def signature(self) -> str:
        return f"bleu:n{self.n},closest"

    def _unpack(self, raw: Mapping[str, Any]) -> Score:
        return Score(
            corpus=dict(zip(self.keys, raw["corpus"], strict=True)),
            per_image=dict(zip(self.keys, raw["per_image"], strict=True)),
            bleu_statistics=BleuStatistics.from_core(raw["totals"]),
            bleu_columns=raw["per_image_stats"],
        )


class _SingleKeyMetric(Metric):
    """A metric with one value per image and one for the corpus."""

    def _unpack(self, raw: Mapping[str, Any]) -> Score:
        key = self.keys[0]
        return Score(corpus={key: raw["corpus"]}, per_image={key: list(raw["per_image"])})


class Meteor(_SingleKeyMetric):
    """METEOR 1.5 (Denkowski & Lavie 2014) as pycocoevalcap runs it (`-l en -norm`):
    exact, stem, WordNet synonym and paraphrase matches, the official beam-search
    alignment and parameters; the corpus value comes from the summed statistics of the
    images (not their mean), as in the official tool.

    The resources (word lists, WordNet, the paraphrase table) come from `data`, else
    `$CAPEVAL_METEOR_DATA`, else an installed pycocoevalcap (`capeval[meteor]`); a
    `capeval.meteor_resources.MeteorResourcesError` says how to get them when they are
    missing. They are compiled once into `cache_dir` (default: the user cache directory).
    """

    name = "meteor"
    keys = ("METEOR",)

    def __init__(self, data: str | os.PathLike[str] | None = None, *, tokenize: bool = True,
                 cache_dir: str | os.PathLike[str] | None = None) -> None:
        super().__init__(tokenize=tokenize)
        self.resources = MeteorResources.find(data)
        self._scorer, self.checksum = load_scorer(
            self.resources, Path(cache_dir) if cache_dir is not None else None)

    @property
    def signature(self) -> str:
        return f"meteor:1.5,en,norm,res-{self.checksum[:8]}"

    def _core_options(self) -> dict[str, Any]:
        return {"meteor": self._scorer}

    def segment_statistics(self, references: Sequence[Sequence[str]],
                           hypotheses: Sequence[str]) -> list[list[float]]:
        """The jar's 23 statistics of each hypothesis against its best reference (captions
        taken as they are: no PTB tokenization)."""
        return self._scorer.segment_stats(list(hypotheses), [list(r) for r in references])


class RougeL(_SingleKeyMetric):
    """ROUGE-L (Lin 2004): LCS F-measure with beta = 1.2, precision and recall each
    maximised over the references."""

    name = "rouge_l"
    keys = ("ROUGE_L",)

    @property
    def signature(self) -> str:
        return "rouge:l,beta1.2"


class CiderD(_SingleKeyMetric):
    """CIDEr-D (Vedantam et al. 2015), reported under the official key "CIDEr".

    `score` uses document frequencies of the references it is given, as the official
    tool does. Built with `references` (a mapping of image id to reference captions),
    the document frequencies and reference vectors are computed once and `score_batch`
    then scores any number of hypotheses against that corpus fast: the reward of
    self-critical sequence training.
    """

    name = "cider_d"
    keys = ("CIDEr",)

    def __init__(
        self, references: Mapping[int, Sequence[str]] | None = None, *, tokenize: bool = True
    ) -> None:
        super().__init__(tokenize=tokenize)
        self._corpus: _core.CiderDCorpus | None = None
        if references is not None:
            ids = list(references)
            self._corpus = _core.CiderDCorpus(
                ids, [list(references[i]) for i in ids], tokenize, _core.CIDER_SIGMA
            )

    @property
    def signature(self) -> str:
        return f"cider:d,n4,sigma{_core.CIDER_SIGMA:g}"

    def score_batch(self, image_ids: Sequence[int], hypotheses: Sequence[str]) -> list[float]:
        """CIDEr-D of `hypotheses[i]` against the prepared references of `image_ids[i]`."""
        if self._corpus is None:
            raise RuntimeError("score_batch needs a prepared corpus: build CiderD(references)")
        return self._corpus.score(list(image_ids), list(hypotheses))


#: Every metric by its name, in report order.
METRICS: dict[str, type[Metric]] = {"bleu": Bleu, "meteor": Meteor, "rouge_l": RougeL,
                                    "cider_d": CiderD}
