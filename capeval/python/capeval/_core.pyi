"""Type stubs of the Rust extension `capeval._core` (see capeval/src/lib.rs)."""

import os
from typing import Any, TypedDict

__version__: str

class _MetricRow(TypedDict):
    name: str
    keys: tuple[str, ...]
    display_names: tuple[str, ...]
    scorer: str

#: Each metric's name, result keys, display names and pycocoevalcap scorer, in report order.
METRICS: tuple[_MetricRow, ...]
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

class MeteorScorer:
    """METEOR with its resources memory-mapped from a cache file."""

    def __init__(self, cache: str | os.PathLike[str]) -> None: ...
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
    """Scores of hypotheses[i] against references[i]; metrics from bleu, meteor (with
    `meteor`), rouge_l, cider_d."""

def numpy_mean(values: list[float]) -> float:
    """`numpy.mean` of the values (pairwise summation), as the official corpus means."""

class CiderDocumentFrequencies:
    """Document frequencies of CIDEr-D n-grams over `num_documents` documents (images)."""

    def __init__(self, ngrams: list[tuple[str, ...]], counts: list[float],
                 num_documents: float) -> None:
        """`ngrams[k]` (1 to 4 tokens) is in `counts[k]` (a whole number) of the documents."""
    @property
    def num_documents(self) -> float: ...
    def __len__(self) -> int: ...
    def entries(self) -> tuple[list[tuple[str, ...]], list[float]]:
        """The n-grams and their counts: unigrams first, then bigrams, trigrams, 4-grams."""

class CiderDCorpus:
    def __init__(
        self,
        image_ids: list[int],
        references: list[list[str]],
        tokenize: bool = True,
        sigma: float = 6.0,
        document_frequencies: CiderDocumentFrequencies | None = None,
    ) -> None:
        """With `document_frequencies` the idf comes from that table, not these references."""
    def __len__(self) -> int: ...
    def document_frequencies(self) -> CiderDocumentFrequencies:
        """The frequencies the corpus scores with: its own, or the table it was given."""
    def score(self, image_ids: list[int], hypotheses: list[str]) -> list[float]: ...
