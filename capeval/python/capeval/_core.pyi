"""Type stubs of the Rust extension `capeval._core` (see capeval/src/lib.rs).

`make lint` checks them against the built extension (mypy's stubtest). The classes are
PyO3 classes: built by `__new__`, and not subclassable (`@final`).
"""

import os
from typing import Any, final

__all__ = [
    "CIDER_SIGMA",
    "METEOR_CACHE_FORMAT",
    "METRICS",
    "CiderDCorpus",
    "CiderDocumentFrequencies",
    "MeteorScorer",
    "__version__",
    "bootstrap_interval",
    "bootstrap_resample",
    "evaluate",
    "meteor_build_cache",
    "meteor_corpus_score",
    "meteor_normalise",
    "meteor_score",
    "meteor_stem",
    "numpy_mean",
    "paired_p_value",
    "tokenize",
]

#: The package version (Cargo.toml's).
__version__: str

#: Each metric as `(name, result keys, display names, pycocoevalcap scorer)`, in report
#: order (see capeval.metric_registry).
METRICS: tuple[tuple[str, tuple[str, ...], tuple[str, ...], str], ...]
CIDER_SIGMA: float

def tokenize(captions: list[str]) -> list[str]:
    """Official PTB tokens of each caption, joined by single spaces."""

def meteor_stem(words: list[str]) -> list[str]:
    """METEOR's English stem of each word (Snowball English, as in meteor-1.5.jar)."""

def meteor_normalise(lines: list[str], prefixes: str) -> list[str]:
    """METEOR's -norm normalisation (English, punctuation kept) of each line."""

METEOR_CACHE_FORMAT: int

def meteor_build_cache(prefixes: str, function_words: str, synsets: str, exceptions: str,
                       paraphrases: str | os.PathLike[str],
                       out: str | os.PathLike[str]) -> None:
    """Compile METEOR's resources into a cache file at `out`."""

@final
class MeteorScorer:
    """METEOR with its resources memory-mapped from a cache file."""

    def __new__(cls, cache: str | os.PathLike[str]) -> MeteorScorer: ...
    @property
    def paraphrase_pairs(self) -> int: ...
    def prepare(self, lines: list[str]) -> list[str]:
        """Each line as the aligner sees it (normalised, lower-cased)."""
    def segment_stats(self, hypotheses: list[str], references: list[list[str]],
                      synonym: bool = True, paraphrase: bool = True) -> list[list[float]]:
        """METEOR's 23 statistics of each hypothesis against its best reference."""

def meteor_score(stats: list[float]) -> float:
    """The METEOR score of one segment's 23 statistics."""

def meteor_corpus_score(stats: list[list[float]]) -> float:
    """The corpus METEOR of segments' statistics, summed as the jar sums them."""

def evaluate(
    references: list[list[str]],
    hypotheses: list[str],
    metrics: list[str],
    tokenize: bool = True,
    meteor: MeteorScorer | None = None,
) -> dict[str, dict[str, Any]]:
    """Scores of hypotheses[i] against references[i], by metric name (a name of
    `METRICS`; "meteor" needs `meteor`)."""

def numpy_mean(values: list[float]) -> float:
    """`numpy.mean` of the values (pairwise summation), as the official corpus means."""

@final
class CiderDocumentFrequencies:
    """Document frequencies of CIDEr-D n-grams over `num_documents` documents (images)."""

    def __new__(cls, ngrams: list[tuple[str, ...]], counts: list[float],
                num_documents: float) -> CiderDocumentFrequencies:
        """`ngrams[k]` (1 to 4 tokens) is in `counts[k]` (a whole number) of the documents."""
    @property
    def num_documents(self) -> float: ...
    def __len__(self) -> int: ...
    def entries(self) -> tuple[list[tuple[str, ...]], list[float]]:
        """The n-grams and their counts: unigrams first, then bigrams, trigrams, 4-grams."""

@final
class CiderDCorpus:
    def __new__(
        cls,
        image_ids: list[int],
        references: list[list[str]],
        tokenize: bool = True,
        sigma: float = ...,
        document_frequencies: CiderDocumentFrequencies | None = None,
    ) -> CiderDCorpus:
        """`sigma` defaults to `CIDER_SIGMA`; with `document_frequencies` the idf comes from
        that table, not these references."""
    def __len__(self) -> int: ...
    def document_frequencies(self) -> CiderDocumentFrequencies:
        """The frequencies the corpus scores with: its own, or the table it was given."""
    def score(self, image_ids: list[int], hypotheses: list[str]) -> list[float]: ...

def bootstrap_resample(systems: list[list[tuple[str, Any]]], resamples: int,
                       seed: int) -> list[list[list[float]]]:
    """Paired bootstrap resamples over images: `systems[s]` holds `(kind, statistics)`
    per metric ("bleu" columns, "meteor" flat 23 per image, "mean" values); returns
    `samples[s][k][r]`, corpus value k of system s on resample r."""

def bootstrap_interval(samples: list[float]) -> tuple[float, float, float]:
    """(mean, lower, upper): the resamples' mean and 95 % percentile interval."""

def paired_p_value(system: list[float], baseline: list[float], observed: float) -> float:
    """The paired bootstrap p-value of a difference `observed` between two systems."""
