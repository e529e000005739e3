"""`evaluate`: score a COCO results file against COCO references, as the official tool does."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from capeval import _core, io
from capeval.metrics import METRICS, BleuStatistics, Metric

__version__ = "0.1.0"

#: What `evaluate` accepts as references: a COCO annotation file (path, parsed JSON,
#: bytes, a pycocotools COCO object) or a mapping of image id to captions.
ReferencesSource = str | os.PathLike[str] | bytes | Mapping[Any, Any] | Any
#: What `evaluate` accepts as results: a COCO results file (path, parsed JSON list,
#: bytes) or a mapping of image id to caption.
ResultsSource = str | os.PathLike[str] | bytes | Sequence[Any] | Mapping[int, str]

#: The tokenizer the official tool uses, and the punctuation removal after it.
TOKENIZER_SIGNATURE = "tok:ptb-corenlp-3.4.1-lower-nopunct"

#: Display names for the official keys.
DISPLAY_NAMES = {
    "Bleu_1": "BLEU-1",
    "Bleu_2": "BLEU-2",
    "Bleu_3": "BLEU-3",
    "Bleu_4": "BLEU-4",
    "METEOR": "METEOR",
    "ROUGE_L": "ROUGE-L",
    "CIDEr": "CIDEr-D",
}


@dataclass(frozen=True)
class Report:
    """Result of `evaluate`.

    `scores` maps the official keys (`Bleu_1`..`Bleu_4`, `ROUGE_L`, `CIDEr`) to corpus
    values; `per_image` maps each scored image id to its values under the same keys;
    `image_ids` lists the scored images in reference-file order; `signature` names the
    tokenizer, metric parameters and corpus size so that a number can be reproduced.
    """

    scores: dict[str, float]
    per_image: dict[int, dict[str, float]]
    image_ids: tuple[int, ...]
    bleu_statistics: BleuStatistics | None
    per_image_bleu_statistics: dict[int, BleuStatistics]
    signature: str

    def __getitem__(self, key: str) -> float:
        return self.scores[key]

    def to_dict(self, *, per_image: bool = False) -> dict[str, Any]:
        """JSON-ready form: scores, BLEU statistics, signature (and per-image scores)."""
        out: dict[str, Any] = {"scores": dict(self.scores), "signature": self.signature}
        if self.bleu_statistics is not None:
            out["bleu_statistics"] = vars(self.bleu_statistics) | {
                "guess": list(self.bleu_statistics.guess),
                "correct": list(self.bleu_statistics.correct),
            }
        if per_image:
            out["per_image"] = per_image_records(self)
        return out

    def table(self) -> str:
        """The corpus scores as an aligned two-column text table."""
        width = max(len(DISPLAY_NAMES.get(k, k)) for k in self.scores)
        lines = [f"{DISPLAY_NAMES.get(k, k):<{width}}  {v:.4f}" for k, v in self.scores.items()]
        return "\n".join(lines)


def per_image_records(report: Report) -> list[dict[str, Any]]:
    """Per-image scores as a list of `{"image_id": ..., <key>: ...}` records."""
    return [{"image_id": i, **report.per_image[i]} for i in report.image_ids]


def evaluate(
    references: ReferencesSource,
    results: ResultsSource,
    metrics: Iterable[str] | None = None,
    *,
    allow_missing: bool = False,
    tokenize: bool = True,
) -> Report:
    """Score `results` against `references` with the official arithmetic.

    `references`: a COCO annotation file (path, parsed JSON, bytes, or a pycocotools
    `COCO`), or a mapping of image id to reference captions. `results`: a COCO results
    file (path, parsed JSON list, bytes), or a mapping of image id to caption.
    `metrics`: names from `bleu`, `rouge_l`, `cider_d` (default: all).
    Images are scored in reference-file order; every reference image needs a result
    unless `allow_missing` is set. Raises `capeval.io.CaptionFileError` on bad input.
    """
    chosen = _choose_metrics(metrics, tokenize)
    refs = _as_references(references)
    res = _as_results(results)
    ids = io.match(
        refs,
        res,
        allow_missing=allow_missing,
        references_source=_source_name(references, "<references>"),
        results_source=_source_name(results, "<results>"),
    )
    raw = _core.evaluate(
        [refs[i] for i in ids], [res[i] for i in ids], [m.name for m in chosen], tokenize
    )
    scores: dict[str, float] = {}
    per_image: dict[int, dict[str, float]] = {i: {} for i in ids}
    bleu_stats = None
    per_image_stats: dict[int, BleuStatistics] = {}
    for metric in chosen:
        result = metric._unpack(raw[metric.name])
        scores.update(result.corpus)
        for key, values in result.per_image.items():
            for i, v in zip(ids, values, strict=True):
                per_image[i][key] = v
        if result.bleu_statistics is not None:
            bleu_stats = result.bleu_statistics
            per_image_stats = dict(zip(ids, result.per_image_bleu_statistics, strict=True))
    return Report(
        scores=scores,
        per_image=per_image,
        image_ids=tuple(ids),
        bleu_statistics=bleu_stats,
        per_image_bleu_statistics=per_image_stats,
        signature=_signature(chosen, [len(refs[i]) for i in ids], tokenize),
    )


def _choose_metrics(names: Iterable[str] | None, tokenize: bool) -> list[Metric]:
    if names is None:
        return [cls(tokenize=tokenize) for cls in METRICS.values()]
    wanted = [n.strip().lower().replace("-", "_") for n in names]
    unknown = [n for n in wanted if n not in METRICS]
    if unknown:
        raise ValueError(f"unknown metric(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(METRICS)}")
    # Report order is the canonical order, whatever order they were asked in.
    return [cls(tokenize=tokenize) for name, cls in METRICS.items() if name in wanted]


def _signature(metrics: Sequence[Metric], ref_counts: Sequence[int], tokenize: bool) -> str:
    low, high = (min(ref_counts), max(ref_counts)) if ref_counts else (0, 0)
    nrefs = str(low) if low == high else f"{low}-{high}"
    parts = [f"capeval:{__version__}", TOKENIZER_SIGNATURE if tokenize else "tok:none"]
    parts += [m.signature for m in metrics]
    parts += [f"nimg:{len(ref_counts)}", f"nrefs:{nrefs}"]
    return "|".join(parts)


def _is_id_mapping(value: object) -> bool:
    return isinstance(value, Mapping) and all(
        isinstance(k, int) and not isinstance(k, bool) for k in value
    ) and len(value) > 0


def _as_references(source: Any) -> io.References:
    if _is_id_mapping(source):
        return {i: [str(c) for c in caps] for i, caps in source.items()}
    return io.load_references(source)


def _as_results(source: Any) -> io.Results:
    if _is_id_mapping(source):
        return {i: str(c) for i, c in source.items()}
    return io.load_results(source)


def _source_name(source: Any, default: str) -> str:
    if isinstance(source, str | os.PathLike):
        return os.fspath(source)
    return default


def dumps_report(report: Report, *, per_image: bool = False) -> str:
    """The report as indented JSON."""
    return json.dumps(report.to_dict(per_image=per_image), indent=2)
