"""Metric classes over the Rust core: `Bleu`, `Meteor`, `RougeL`, `CiderD`.

Each metric scores hypotheses against their references (`references[i]` is the list of
reference captions of `hypotheses[i]`) and returns a `Score`: corpus values and
per-image values under the official pycocoevalcap keys (BLEU a `BleuScore`, which adds
its statistics). Captions are PTB-tokenized first unless the metric was made with
`tokenize=False` (for captions already tokenized).

CIDEr-D's document frequencies can also come from a table saved by
`save_document_frequencies` (or by self-critical training code's `prepro_ngrams.py`):
see `load_document_frequencies`.
"""

from __future__ import annotations

import os
import pickle
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, Generic, TypeVar

from capeval import _core, io, metric_registry
from capeval.meteor_resources import MeteorResources, load_scorer

#: CIDEr-D document frequencies, as the core holds them (see `load_document_frequencies`).
DocumentFrequencies = _core.CiderDocumentFrequencies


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
    #: What the corpus values are recomputed from on a resample of the images (see
    #: `capeval.significance`): `("bleu", statistics columns)`, `("meteor", 23 statistics
    #: per image, flat)` or `("mean", per-image values)`; None: the mean of `per_image`.
    resampling: tuple[str, Any] | None = field(default=None, repr=False, compare=False,
                                               kw_only=True)

    def resampling_statistics(self) -> tuple[str, Any]:
        """`resampling`, or the per-image values of a one-key mean metric."""
        if self.resampling is not None:
            return self.resampling
        if len(self.per_image) != 1:
            raise ValueError("a metric of several keys needs its resampling statistics")
        return ("mean", next(iter(self.per_image.values())))


@dataclass(frozen=True)
class BleuScore(Score):
    """BLEU's result, with the statistics behind it (what `Bleu.score` returns)."""

    #: The statistics summed over the corpus, which corpus BLEU is computed from.
    bleu_statistics: BleuStatistics
    #: The core's per-image statistics, as columns (see `per_image_bleu_statistics`).
    bleu_columns: Mapping[str, Any] = field(repr=False)

    @cached_property
    def per_image_bleu_statistics(self) -> list[BleuStatistics]:
        """BLEU statistics of each image, in input order (built on first use)."""
        return per_image_statistics(self.bleu_columns)


#: The type of score a metric returns: `Score`, or one with more fields (`BleuScore`).
ScoreT = TypeVar("ScoreT", bound=Score)


class Metric(ABC, Generic[ScoreT]):
    """Base of the metrics: the core computes, the subclass names and unpacks.

    `capeval.evaluate` computes several metrics in one call of the core (the captions
    tokenized once) through two public hooks: it passes every metric's `core_options` to
    `_core.evaluate` with their names, then gives each metric its entry of the result to
    `unpack`.
    """

    #: Name the core and the `metrics=` arguments use (a name of `metric_registry.NAMES`).
    name: ClassVar[str]
    #: Official result keys, as pycocoevalcap reports them: the registry's, by `name`.
    keys: ClassVar[tuple[str, ...]]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__:  # a concrete metric: the core says what it reports
            cls.keys = metric_registry.info(cls.name).keys

    def __init__(self, *, tokenize: bool = True) -> None:
        self.tokenize = tokenize

    @property
    @abstractmethod
    def signature(self) -> str:
        """Short description of the metric's parameters, for the report signature."""

    @abstractmethod
    def unpack(self, raw: Mapping[str, Any]) -> ScoreT:
        """This metric's `Score` from its entry of `_core.evaluate`'s result (the dict
        under its `name`: corpus and per-image values, BLEU's statistics)."""

    def core_options(self) -> dict[str, Any]:
        """Keyword arguments `_core.evaluate` needs to compute this metric: its resources
        (METEOR's scorer), none for most metrics."""
        return {}

    def _raw(self, references: list[list[str]], hypotheses: list[str],
             tokenize: bool) -> Mapping[str, Any]:
        """The core's result for this metric on these pairs."""
        raw = _core.evaluate(references, hypotheses, [self.name], tokenize,
                             **self.core_options())
        return raw[self.name]

    def score(self, references: Sequence[Sequence[str]], hypotheses: Sequence[str]) -> ScoreT:
        """Score `hypotheses[i]` against `references[i]` for every i."""
        refs = [list(r) for r in references]
        return self.unpack(self._raw(refs, list(hypotheses), self.tokenize))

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
        raw = self._raw([list(gts[i]) for i in ids], [res[i][0] for i in ids], False)
        result = self.unpack(raw)
        if len(self.keys) == 1:
            key = self.keys[0]
            return result.corpus[key], result.per_image[key]
        return ([result.corpus[k] for k in self.keys], [result.per_image[k] for k in self.keys])


class Bleu(Metric[BleuScore]):
    """BLEU-1..n (Papineni et al. 2002) with the official "closest" reference length and
    smoothing constants; corpus BLEU comes from summed statistics, not from a mean."""

    name = "bleu"

    def __init__(self, n: int = 4, *, tokenize: bool = True) -> None:
        if n != 4:
            raise ValueError("Bleu supports n=4 (the official setting); read Bleu_1..Bleu_3 "
                             "off the same result")
        super().__init__(tokenize=tokenize)
        self.n = n

    @property
    def signature(self) -> str:
        return f"bleu:n{self.n},closest"

    def unpack(self, raw: Mapping[str, Any]) -> BleuScore:
        return BleuScore(
            corpus=dict(zip(self.keys, raw["corpus"], strict=True)),
            per_image=dict(zip(self.keys, raw["per_image"], strict=True)),
            bleu_statistics=BleuStatistics.from_core(raw["totals"]),
            bleu_columns=raw["per_image_stats"],
            resampling=("bleu", raw["per_image_stats"]),
        )


class _SingleKeyMetric(Metric[Score]):
    """A metric with one value per image and one for the corpus."""

    def unpack(self, raw: Mapping[str, Any]) -> Score:
        key = self.keys[0]
        # METEOR's corpus value comes from summed statistics, the others' from the mean.
        resampling = ("meteor", raw["per_image_stats"]) if "per_image_stats" in raw else None
        return Score(corpus={key: raw["corpus"]}, per_image={key: list(raw["per_image"])},
                     resampling=resampling)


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

    def __init__(self, data: str | os.PathLike[str] | None = None, *, tokenize: bool = True,
                 cache_dir: str | os.PathLike[str] | None = None) -> None:
        super().__init__(tokenize=tokenize)
        self.resources = MeteorResources.find(data)
        self._scorer, self.checksum = load_scorer(
            self.resources, Path(cache_dir) if cache_dir is not None else None)

    @property
    def signature(self) -> str:
        return f"meteor:1.5,en,norm,res-{self.checksum[:8]}"

    def core_options(self) -> dict[str, Any]:
        return {"meteor": self._scorer}

    @property
    def scorer(self) -> _core.MeteorScorer:
        """The core's scorer: `prepare` (lines as the aligner sees them) and
        `segment_stats` with the synonym and paraphrase matchers switchable."""
        return self._scorer

    def segment_statistics(self, references: Sequence[Sequence[str]],
                           hypotheses: Sequence[str]) -> list[list[float]]:
        """The jar's 23 statistics of each hypothesis against its best reference (captions
        taken as they are: no PTB tokenization)."""
        return self._scorer.segment_stats(list(hypotheses), [list(r) for r in references])


class RougeL(_SingleKeyMetric):
    """ROUGE-L (Lin 2004): LCS F-measure with beta = 1.2, precision and recall each
    maximised over the references."""

    name = "rouge_l"

    @property
    def signature(self) -> str:
        return "rouge:l,beta1.2"


class CiderD(_SingleKeyMetric):
    """CIDEr-D (Vedantam et al. 2015), reported under the official key "CIDEr".

    `score` uses document frequencies of the references it is given, as the official
    tool does. Built with `references` (a mapping of image id to reference captions, or
    a COCO annotation file: path, parsed JSON or pycocotools `COCO`), the document
    frequencies and reference vectors are computed once and `score_batch` then scores any
    number of hypotheses against that corpus fast: the reward of self-critical sequence
    training.

    `df`: "corpus" (the default) takes the document frequencies from the references; a
    table (a pickle path, its loaded dict, or `DocumentFrequencies`; see
    `load_document_frequencies`) gives them instead, for `score`, `compute_score` and
    `score_batch` alike, as self-critical training code does with `CiderD(df=...)`.
    """

    name = "cider_d"

    def __init__(
        self,
        references: Mapping[int, Sequence[str]] | str | os.PathLike[str] | Any | None = None,
        *,
        tokenize: bool = True,
        df: str | os.PathLike[str] | Mapping[str, Any] | DocumentFrequencies | None = None,
    ) -> None:
        super().__init__(tokenize=tokenize)
        self._frequencies = None if uses_corpus_frequencies(df) else load_document_frequencies(df)
        self._corpus: _core.CiderDCorpus | None = None
        if references is not None:
            ids, refs = _reference_lists(references)
            self._corpus = _core.CiderDCorpus(ids, refs, tokenize, _core.CIDER_SIGMA,
                                              self._frequencies)

    @classmethod
    def from_document_frequencies(
        cls,
        df: str | os.PathLike[str] | Mapping[str, Any] | DocumentFrequencies,
        references: Mapping[int, Sequence[str]] | str | os.PathLike[str] | Any | None = None,
        *,
        tokenize: bool = True,
    ) -> CiderD:
        """A scorer whose idf comes from the table `df` (see `load_document_frequencies`),
        over `references` for `score_batch` if given."""
        return cls(references, tokenize=tokenize, df=df)

    @property
    def signature(self) -> str:
        base = f"cider:d,n4,sigma{_core.CIDER_SIGMA:g}"
        if self._frequencies is None:
            return base
        return f"{base},df-table-{self._frequencies.num_documents:g}docs"

    @property
    def document_frequencies(self) -> DocumentFrequencies | None:
        """The document frequencies this scorer uses: the table it was given, else those
        of its prepared corpus (None for a scorer with neither)."""
        if self._frequencies is not None:
            return self._frequencies
        return self._corpus.document_frequencies() if self._corpus is not None else None

    def save_document_frequencies(self, path: str | os.PathLike[str]) -> None:
        """Write `document_frequencies` as a pickle in the layout self-critical training
        code loads (`CiderD(df=path)`): see `save_document_frequencies`."""
        table = self.document_frequencies
        if table is None:
            raise RuntimeError("no document frequencies to save: build CiderD(references)")
        save_document_frequencies(table, path)

    def _raw(self, references: list[list[str]], hypotheses: list[str],
             tokenize: bool) -> Mapping[str, Any]:
        if self._frequencies is None:
            return super()._raw(references, hypotheses, tokenize)
        if len(references) != len(hypotheses):
            raise ValueError(f"{len(references)} reference lists but {len(hypotheses)} "
                             "hypotheses: need one hypothesis per image")
        positions = list(range(len(references)))
        corpus = _core.CiderDCorpus(positions, references, tokenize, _core.CIDER_SIGMA,
                                    self._frequencies)
        per_image = corpus.score(positions, hypotheses)
        return {"corpus": _core.numpy_mean(per_image), "per_image": per_image}

    def score_batch(self, image_ids: Sequence[int], hypotheses: Sequence[str]) -> list[float]:
        """CIDEr-D of `hypotheses[i]` against the prepared references of `image_ids[i]`."""
        if self._corpus is None:
            raise RuntimeError("score_batch needs a prepared corpus: build CiderD(references)")
        ids = _checked_ids(image_ids)
        return self._corpus.score(ids, _checked_captions(hypotheses))


def uses_corpus_frequencies(df: Any) -> bool:
    """Whether a CIDEr-D `df=` argument asks for the document frequencies of the
    references scored (None or "corpus") rather than for a table."""
    return df is None or (isinstance(df, str) and df == "corpus")


def _reference_lists(references: Any) -> tuple[list[int], list[list[str]]]:
    """Image ids and their reference lists from a mapping of id to captions, or from a
    COCO annotation file (path, bytes, parsed JSON, pycocotools COCO)."""
    if not isinstance(references, Mapping) or "images" in references or (
            "annotations" in references):
        references = io.load_references(references)
    ids, lists = [], []
    for key, captions in references.items():
        if type(key) is int and type(captions) is list and captions and all(
                type(c) is str for c in captions):  # fast path: a well-formed entry
            ids.append(key)
            lists.append(captions)
            continue
        ids.append(io.check_image_id(key, "references"))
        lists.append(checked_reference_list(f"references[{key!r}]", captions))
    return ids, lists


def checked_reference_list(where: str, captions: Any) -> list[str]:
    """`captions` as a list of reference captions, else a one-line error naming `where`
    (a str alone, another type, a caption that is no str, no caption at all)."""
    if isinstance(captions, str):
        raise TypeError(f"{where} is a str, not a list of reference captions. Fix: wrap it "
                        f"in a list: [{_short(captions)!r}]")
    if not isinstance(captions, Sequence):
        raise TypeError(f"{where} is {io.kind_of(captions)}, not a list of reference captions")
    for j, caption in enumerate(captions):
        if not isinstance(caption, str):
            raise TypeError(f"{where}[{j}] is {io.kind_of(caption)}, not a str caption")
    if not captions:
        raise ValueError(f"{where} has no reference captions. Fix: give it at least one, or "
                         "leave the image out")
    return list(captions)


def _checked_ids(image_ids: Any) -> list[int]:
    if isinstance(image_ids, str | bytes) or not isinstance(image_ids, Iterable):
        raise TypeError(f"image_ids is {io.kind_of(image_ids)}, not a list of image ids. "
                        "Fix: give one id per hypothesis, e.g. score_batch([42], ['a cat'])")
    return [io.check_image_id(i, f"image_ids[{k}]") for k, i in enumerate(image_ids)]


def _checked_captions(hypotheses: Any) -> list[str]:
    if isinstance(hypotheses, str):
        raise TypeError("hypotheses is a str, not a list of captions. Fix: give one caption "
                        f"per image id, e.g. score_batch([42], [{_short(hypotheses)!r}])")
    if not isinstance(hypotheses, Iterable):
        raise TypeError(f"hypotheses is {io.kind_of(hypotheses)}, not a list of captions")
    captions = list(hypotheses)
    for k, caption in enumerate(captions):
        if not isinstance(caption, str):
            raise TypeError(f"hypotheses[{k}] is {io.kind_of(caption)}, not a str caption")
    return captions


def _short(text: str) -> str:
    return text if len(text) <= 30 else text[:27] + "..."


# --------------------------------------------------------------------------------------
# Document-frequency tables (the pickles of self-critical training code)


class _TableUnpickler(pickle.Unpickler):
    """Unpickles only what a document-frequency table holds (dicts, tuples, strings,
    numbers, a `defaultdict(float)`): a pickle naming anything else is refused rather
    than run, since unpickling can call whatever the file names."""

    ALLOWED: ClassVar[set[tuple[str, str]]] = {
        ("collections", "defaultdict"), ("builtins", "float"), ("builtins", "int"),
        ("__builtin__", "float"), ("__builtin__", "int"), ("__builtin__", "long"),
        # numpy numbers (a ref_len written as np.float64, say)
        ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
        ("numpy", "dtype"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self.ALLOWED:
            return super().find_class(module, name)
        raise pickle.UnpicklingError(
            f"the pickle holds a {module}.{name} object, and a document-frequency table "
            "holds only dicts, tuples, strings and numbers (not loaded: unpickling it could "
            "run code)")


def load_document_frequencies(
    source: str | os.PathLike[str] | Mapping[str, Any] | DocumentFrequencies,
) -> DocumentFrequencies:
    """CIDEr-D document frequencies from a table in the layout self-critical training
    code uses (ruotianluo's `prepro_ngrams.py` pickles, `CiderD(df=...)`)::

        {"document_frequency": {("a",): 40447.0, ("a", "man"): 8321.0, ...},
         "ref_len": 40504}

    `document_frequency` maps n-grams (tuples of 1 to 4 tokens) to the number of images
    whose references contain them; `ref_len` is the number of images counted (its log is
    taken when scoring, as the official code does). Integer tokens, as some tables hold
    vocabulary ids, are read as their decimal strings: captions are then scored as
    strings of ids ("23 5 0"), as that code writes them.

    `source`: a path to the pickle (Python 2 pickles load too; anything but dicts,
    tuples, strings and numbers is refused), the loaded dict, or `DocumentFrequencies`
    (returned as is). Raises ValueError/TypeError naming what is wrong with the table.
    """
    if isinstance(source, DocumentFrequencies):
        return source
    name = "<table>"
    if isinstance(source, str | os.PathLike):
        name = os.fspath(source)
        source = _read_table(name)
    if not isinstance(source, Mapping):
        raise TypeError(f"{name}: a document-frequency table is a dict with "
                        f"'document_frequency' and 'ref_len', not {io.kind_of(source)}")
    missing = [k for k in ("document_frequency", "ref_len") if k not in source]
    if missing:
        raise ValueError(f"{name}: the table has no {' or '.join(map(repr, missing))} "
                         f"(keys: {', '.join(map(repr, list(source)[:6]))}). Fix: give "
                         "{'document_frequency': {ngram_tuple: count}, 'ref_len': images}")
    frequencies, ref_len = source["document_frequency"], source["ref_len"]
    if isinstance(ref_len, bool) or not hasattr(ref_len, "__float__"):
        raise TypeError(f"{name}: 'ref_len' is {ref_len!r}: it must be the number of images "
                        "the frequencies were counted over")
    if not isinstance(frequencies, Mapping):
        raise TypeError(f"{name}: 'document_frequency' is {io.kind_of(frequencies)}, "
                        "not a dict of n-gram tuples to counts")
    ngrams, counts = list(frequencies.keys()), list(frequencies.values())
    if ngrams and not all(isinstance(t, str) for t in ngrams[0]):
        ngrams = [_token_strings(g, name) for g in ngrams]
    try:
        return DocumentFrequencies(ngrams, counts, float(ref_len))
    except TypeError:
        raise TypeError(_first_bad_entry(frequencies, name)) from None
    except ValueError as error:
        raise ValueError(f"{name}: {error}") from None


def _read_table(path: str) -> Any:
    try:
        with open(path, "rb") as f:
            return _TableUnpickler(f, encoding="latin1").load()
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such document-frequency table. Fix: write one "
                                "with `capeval cider-df REFS OUT`") from None
    except (pickle.UnpicklingError, EOFError, ValueError, TypeError, AttributeError,
            ImportError, IndexError) as error:
        raise ValueError(f"{path}: not a document-frequency pickle ({error})") from None


def _token_strings(ngram: Any, name: str) -> tuple[str, ...]:
    """An n-gram key with integer tokens (vocabulary ids) as decimal strings."""
    if not isinstance(ngram, tuple):
        raise TypeError(f"{name}: the n-gram key {ngram!r} is {io.kind_of(ngram)}, "
                        "not a tuple of tokens")
    return tuple(t if isinstance(t, str) else _id_token(t, ngram, name) for t in ngram)


def _id_token(token: Any, ngram: tuple, name: str) -> str:
    if isinstance(token, int) and not isinstance(token, bool):
        return str(token)
    raise TypeError(f"{name}: the n-gram {ngram!r} holds {token!r}, "
                    f"{io.kind_of(token)}: tokens are strings (or integer ids)")


def _first_bad_entry(frequencies: Mapping[Any, Any], name: str) -> str:
    """Why the core refused the table: the first entry of the wrong type."""
    for ngram, count in frequencies.items():
        if not isinstance(ngram, tuple) or not all(isinstance(t, str | int) for t in ngram):
            return (f"{name}: the n-gram key {ngram!r} is not a tuple of tokens (strings); "
                    "keys look like ('a', 'man')")
        if isinstance(count, bool) or not isinstance(count, int | float):
            return (f"{name}: the document frequency of {ngram!r} is {count!r}, not a "
                    "number of images")
    return f"{name}: the table has entries of the wrong type"


def save_document_frequencies(frequencies: DocumentFrequencies,
                              path: str | os.PathLike[str]) -> None:
    """Write `frequencies` to `path` as a pickle in the layout self-critical training
    code loads: `{'document_frequency': defaultdict(float, {ngram_tuple: count}),
    'ref_len': number_of_images}` (a `defaultdict`, as `prepro_ngrams.py` writes it, since
    that code looks unseen n-grams up in it)."""
    ngrams, counts = frequencies.entries()
    table = defaultdict(float, zip(ngrams, counts, strict=True))
    documents = frequencies.num_documents
    ref_len = int(documents) if documents.is_integer() else documents
    with open(path, "wb") as f:
        pickle.dump({"document_frequency": table, "ref_len": ref_len}, f,
                    protocol=pickle.HIGHEST_PROTOCOL)


def _in_report_order(classes: Iterable[type[Metric]]) -> dict[str, type[Metric]]:
    """`classes` by name, in the registry's order; each metric of the core needs one."""
    by_name = {cls.name: cls for cls in classes}
    missing = [name for name in metric_registry.CORE_NAMES if name not in by_name]
    if missing:
        raise ImportError(f"the core computes {', '.join(missing)}, which capeval.metrics "
                          "has no Metric class for")
    return {name: by_name[name] for name in metric_registry.CORE_NAMES}


#: Every metric of the core by its name, in report order (SPICE is `capeval.spice`).
METRICS: dict[str, type[Metric]] = _in_report_order([Bleu, Meteor, RougeL, CiderD])
