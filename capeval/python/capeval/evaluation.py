"""`evaluate`: score a COCO results file against COCO references, as the official tool does."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any

from capeval import _core, io, metric_registry
from capeval.metrics import METRICS, BleuScore, BleuStatistics, Meteor, Metric

if TYPE_CHECKING:  # capeval.spice imports this module's neighbours; SPICE loads on use
    from capeval.spice import SpiceScore

#: The package version: Cargo.toml's, compiled into the core.
__version__: str = _core.__version__

#: What `evaluate` accepts as references: a COCO annotation file (path, parsed JSON,
#: bytes, a pycocotools COCO object) or a mapping of image id to captions.
ReferencesSource = str | os.PathLike[str] | bytes | Mapping[Any, Any] | Any
#: What `evaluate` accepts as results: a COCO results file (path, parsed JSON list,
#: bytes) or a mapping of image id to caption.
ResultsSource = str | os.PathLike[str] | bytes | Sequence[Any] | Mapping[int, str]

#: The tokenizer the official tool uses, and the punctuation removal after it.
TOKENIZER_SIGNATURE = "tok:ptb-corenlp-3.4.1-lower-nopunct"

#: Display names for the official keys, in report order (the core's, via the registry).
DISPLAY_NAMES: dict[str, str] = metric_registry.DISPLAY_NAMES


@dataclass(frozen=True)
class Report:
    """Result of `evaluate`.

    `scores` maps the official keys (`Bleu_1`..`Bleu_4`, `METEOR`, `ROUGE_L`, `CIDEr`) to corpus
    values; `per_image` maps each scored image id to its values under the same keys;
    `image_ids` lists the scored images in reference-file order; `signature` names the
    tokenizer, metric parameters and corpus size so that a number can be reproduced.
    """

    scores: dict[str, float]
    image_ids: tuple[int, ...]
    #: Per-image values by key, in `image_ids` order (what `per_image` is built from).
    columns: dict[str, list[float]]
    signature: str
    #: BLEU's score with its statistics (None when BLEU was not computed).
    bleu: BleuScore | None = field(default=None, repr=False)
    #: SPICE's score with each image's categories (None when SPICE was not computed).
    spice: SpiceScore | None = field(default=None, repr=False)
    #: Per metric name, its result keys and what resampling recomputes them from
    #: (`Score.resampling_statistics`): what `capeval.significance` works on.
    resampling: dict[str, tuple[tuple[str, ...], tuple[str, Any]]] = field(
        default_factory=dict, repr=False)

    def __getitem__(self, key: str) -> float:
        return self.scores[key]

    @cached_property
    def per_image(self) -> dict[int, dict[str, float]]:
        """Per image id, its values under the official keys."""
        keys = list(self.columns)
        rows = zip(*(self.columns[k] for k in keys), strict=True)
        return {i: dict(zip(keys, row, strict=True)) for i, row in zip(self.image_ids, rows,
                                                                     strict=True)}

    @property
    def bleu_statistics(self) -> BleuStatistics | None:
        """BLEU's statistics summed over the corpus (None when BLEU was not computed)."""
        return self.bleu.bleu_statistics if self.bleu is not None else None

    @cached_property
    def per_image_bleu_statistics(self) -> dict[int, BleuStatistics]:
        """Per image id, its BLEU statistics (empty when BLEU was not computed)."""
        if self.bleu is None:
            return {}
        return dict(zip(self.image_ids, self.bleu.per_image_bleu_statistics, strict=True))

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

    def table(self, intervals: Mapping[str, Any] | None = None) -> str:
        """The corpus scores as an aligned text table; with `intervals` (key -> an
        estimate with `lower` and `upper`, `capeval.significance`) a third column."""
        width = max(len(DISPLAY_NAMES.get(k, k)) for k in self.scores)
        lines = [f"{DISPLAY_NAMES.get(k, k):<{width}}  {v:.4f}"
                 + (f"  [{intervals[k].lower:.4f}, {intervals[k].upper:.4f}]" if intervals
                    else "")
                 for k, v in self.scores.items()]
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
    meteor_data: str | os.PathLike[str] | None = None,
    spice: Any = None,
    progress: Callable[[str], None] | None = None,
) -> Report:
    """Score `results` against `references` with the official arithmetic.

    `references`: a COCO annotation file (path, parsed JSON, bytes, or a pycocotools
    `COCO`), or a mapping of image id to reference captions. `results`: a COCO results
    file (path, parsed JSON list, bytes), or a mapping of image id to caption.
    `metrics`: names from `bleu`, `meteor`, `rouge_l`, `cider_d` (default: these four)
    and `spice` (the official Java jar, opt-in: see `capeval.spice`).
    `meteor_data`: where METEOR's resources are (see `capeval.Meteor`); `spice`: a
    `capeval.spice.Spice` to run SPICE with (default: one with the default settings);
    `progress`: gets SPICE's progress lines.
    Images are scored in reference-file order; every reference image needs a result
    unless `allow_missing` is set. Raises `capeval.io.CaptionFileError` on bad input,
    `capeval.meteor_resources.MeteorResourcesError` when METEOR's resources are missing
    and `capeval.spice_resources.SpiceUnavailableError` when SPICE cannot run.
    """
    chosen, with_spice = _choose_metrics(metrics, tokenize, meteor_data)
    if with_spice and spice is None:
        from capeval.spice import Spice

        spice = Spice(tokenize=tokenize)  # fails now, before anything is scored
    refs = _as_references(references)
    res = _as_results(results)
    ids = io.match(
        refs,
        res,
        allow_missing=allow_missing,
        references_source=_source_name(references, "<references>"),
        results_source=_source_name(results, "<results>"),
    )
    options: dict[str, Any] = {}
    for metric in chosen:
        options.update(metric.core_options())
    try:
        raw = _core.evaluate(
            [refs[i] for i in ids], [res[i] for i in ids], [m.name for m in chosen], tokenize,
            **options,
        ) if chosen else {}
    except TypeError as error:  # only mappings can get here: files are validated on load
        problems = _mapping_problems(refs, res)
        if not problems:
            raise
        raise io.CaptionFileError("<references and results>", problems) from error
    scores: dict[str, float] = {}
    columns: dict[str, list[float]] = {}
    bleu = None
    resampling = {}
    for metric in chosen:
        result = metric.unpack(raw[metric.name])
        scores.update(result.corpus)
        columns.update(result.per_image)
        resampling[metric.name] = (metric.keys, result.resampling_statistics())
        if isinstance(result, BleuScore):
            bleu = result
    spice_score = None
    if with_spice:
        spice_score = spice.score([refs[i] for i in ids], [res[i] for i in ids], ids,
                                  progress=progress)
        scores.update(spice_score.corpus)
        columns.update(spice_score.per_image)
        resampling[spice.name] = (spice.keys, spice_score.resampling_statistics())
    return Report(
        scores=scores,
        image_ids=tuple(ids),
        columns=columns,
        signature=_signature([*chosen, *([spice] if with_spice else [])],
                             [len(refs[i]) for i in ids], tokenize),
        bleu=bleu,
        spice=spice_score,
        resampling=resampling,
    )


def _choose_metrics(names: Iterable[str] | None, tokenize: bool,
                    meteor_data: str | os.PathLike[str] | None) -> tuple[list[Metric], bool]:
    """The core's metrics wanted, in report order, and whether SPICE is wanted too."""
    wanted = list(METRICS) if names is None else [
        n.strip().lower().replace("-", "_") for n in names]
    unknown = [n for n in wanted if n not in metric_registry.NAMES]
    if unknown:
        raise ValueError(f"unknown metric(s) {', '.join(unknown)}; choose from "
                         f"{', '.join(metric_registry.NAMES)}")
    if not wanted:
        raise ValueError(f"no metric chosen; choose from {', '.join(metric_registry.NAMES)}")

    def make(cls: type[Metric]) -> Metric:
        if cls is Meteor:
            return Meteor(meteor_data, tokenize=tokenize)
        return cls(tokenize=tokenize)

    # Report order is the canonical order, whatever order they were asked in.
    return [make(cls) for name, cls in METRICS.items() if name in wanted], "spice" in wanted


def _signature(metrics: Sequence[Any], ref_counts: Sequence[int], tokenize: bool) -> str:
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
    return source if _is_id_mapping(source) else io.load_references(source)


def _as_results(source: Any) -> io.Results:
    return source if _is_id_mapping(source) else io.load_results(source)


def _mapping_problems(refs: Mapping[int, Any], res: Mapping[int, Any]) -> list[io.Problem]:
    """What is wrong with id mappings passed in place of files (checked only on failure)."""
    problems = [
        io.Problem(f"references[{i}]", "needs a non-empty list of caption strings",
                   "map each image id to a list of str captions")
        for i, caps in refs.items()
        if isinstance(caps, str) or not caps or not all(isinstance(c, str) for c in caps)
    ]
    problems += [
        io.Problem(f"results[{i}]", f"caption is {type(c).__name__}, not str",
                   "map each image id to one caption string")
        for i, c in res.items()
        if not isinstance(c, str)
    ]
    return problems


def _source_name(source: Any, default: str) -> str:
    if isinstance(source, str | os.PathLike):
        return os.fspath(source)
    return default

