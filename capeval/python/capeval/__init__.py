"""capeval: exact, Java-free MS COCO caption metrics.

>>> import capeval
>>> report = capeval.evaluate("captions_val2014.json", "results.json")
>>> report["CIDEr"], report.signature

Scores reproduce pycocoevalcap 1.2 (the official COCO caption evaluation) to the last
bits; the PTB tokenizer and the metrics run in a Rust core, parallel over images.
"""

from capeval import _core
from capeval.evaluation import Report, __version__, evaluate
from capeval.io import CaptionFileError, Problem, load_references, load_results
from capeval.meteor_resources import MeteorResourcesError
from capeval.metrics import (
    Bleu,
    BleuScore,
    BleuStatistics,
    CiderD,
    DocumentFrequencies,
    Meteor,
    Metric,
    RougeL,
    Score,
    load_document_frequencies,
    save_document_frequencies,
)
from capeval.significance import Comparison, Estimate, compare, confidence_intervals

__all__ = [
    "Bleu",
    "BleuScore",
    "BleuStatistics",
    "CaptionFileError",
    "CiderD",
    "Comparison",
    "DocumentFrequencies",
    "Estimate",
    "Meteor",
    "MeteorResourcesError",
    "Metric",
    "Problem",
    "Report",
    "RougeL",
    "Score",
    "__version__",
    "compare",
    "confidence_intervals",
    "evaluate",
    "load_document_frequencies",
    "load_references",
    "load_results",
    "save_document_frequencies",
    "tokenize",
]


def tokenize(captions: list[str]) -> list[str]:
    """Official tokens of each caption (PTB tokenizer, lowercased, punctuation removed),
    joined by single spaces: what pycocoevalcap's `PTBTokenizer` returns for this batch.

    The captions are one batch, as in the official tool, whose lexer looks past the end
    of a caption: a final `K.` loses its period when the next caption starts with `The`.
    `evaluate` batches references and results the way the official wrapper does.
    """
    if isinstance(captions, str):
        raise TypeError("tokenize takes a list of captions; wrap a single caption in a list")
    return _core.tokenize(list(captions))
