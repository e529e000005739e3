"""Confidence intervals and paired significance tests by bootstrap resampling over images.

>>> report = capeval.evaluate(refs, "results.json")
>>> capeval.significance.confidence_intervals(report)["CIDEr"]
Estimate(score=0.873, mean=0.873, lower=0.861, upper=0.886)
>>> comparison = capeval.compare(refs, {"baseline": "a.json", "ours": "b.json"})
>>> comparison.differences["ours"]["CIDEr"].p_value

Each of `resamples` resamples draws as many images as were scored, with replacement, and
recomputes every corpus score from the drawn images exactly as the full score is computed
(BLEU and METEOR from summed statistics, ROUGE-L, CIDEr-D and SPICE as means; CIDEr-D's
document frequencies stay those of the whole reference set). A system's interval is the
2.5th-97.5th percentile of its resampled scores. Systems compared are resampled with the
same draws (paired), and a difference's p-value is the paired bootstrap test's (Koehn
2004, as sacrebleu computes it): the share of resamples whose absolute difference,
centred on its mean, reaches the observed one, (c + 1) / (R + 1). The resampling runs in
the Rust core (`capeval-core`'s `bootstrap` module, which documents its random stream).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from capeval import _core
from capeval.evaluation import (
    DISPLAY_NAMES,
    ReferencesSource,
    Report,
    ResultsSource,
    _as_references,
    evaluate,
)

DEFAULT_RESAMPLES = 1000
#: sacrebleu's default seed; any integer 0 <= seed < 2^64.
DEFAULT_SEED = 12345
#: p-values below this are marked significant in tables.
SIGNIFICANCE_LEVEL = 0.05


@dataclass(frozen=True)
class Estimate:
    """A corpus score and its bootstrap distribution: the score of the full corpus, the
    mean of the resampled scores and their 95 % percentile interval."""

    score: float
    mean: float
    lower: float
    upper: float


@dataclass(frozen=True)
class Difference:
    """A system's score minus the baseline's (full corpus), with the paired bootstrap
    p-value of that difference."""

    delta: float
    p_value: float

    @property
    def significant(self) -> bool:
        return self.p_value < SIGNIFICANCE_LEVEL


@dataclass(frozen=True)
class Comparison:
    """Systems scored on the same images and resampled together; the first is the
    baseline every other is compared with."""

    systems: tuple[str, ...]
    #: Result keys in report order (`Bleu_1`, ..., `CIDEr`).
    keys: tuple[str, ...]
    #: system -> key -> its estimate.
    estimates: dict[str, dict[str, Estimate]]
    #: Every system but the baseline -> key -> its difference from the baseline.
    differences: dict[str, dict[str, Difference]]
    resamples: int
    seed: int
    images: int

    @property
    def baseline(self) -> str:
        return self.systems[0]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "baseline": self.baseline, "resamples": self.resamples, "seed": self.seed,
            "images": self.images, "confidence": 0.95,
            "systems": {
                name: {key: asdict(self.estimates[name][key])
                       | (asdict(self.differences[name][key]) if name in self.differences
                          else {})
                       for key in self.keys}
                for name in self.systems
            },
        }

    def table(self) -> str:
        """Per metric key and system: score, 95 % interval, and the difference from the
        baseline with its p-value (`*` below 0.05)."""
        width = max(len(s) for s in self.systems)
        shown = {k: DISPLAY_NAMES.get(k, k) for k in self.keys}
        kw = max(len(v) for v in shown.values())
        lines = [f"{'metric':<{kw}}  {'system':<{width}}  {'score':>7}  {'95% interval':<17}"
                 f"  {'vs baseline':>11}  {'p':>6}"]
        for key in self.keys:
            for i, name in enumerate(self.systems):
                e = self.estimates[name][key]
                line = (f"{shown[key] if i == 0 else '':<{kw}}  {name:<{width}}  "
                        f"{e.score:7.4f}  [{e.lower:.4f}, {e.upper:.4f}]")
                if name in self.differences:
                    d = self.differences[name][key]
                    line += f"  {d.delta:+11.4f}  {d.p_value:6.4f}{' *' if d.significant else ''}"
                lines.append(line.rstrip())
        lines.append(f"baseline: {self.baseline}; {self.resamples} paired resamples of "
                     f"{self.images} images (seed {self.seed}); * p < {SIGNIFICANCE_LEVEL}")
        return "\n".join(lines)


def _check(resamples: int, seed: int) -> None:
    if resamples < 1:
        raise ValueError(f"resamples = {resamples}: use 1 or more (1,000 is the usual)")
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed = {seed}: use an integer from 0 to 2^64 - 1")


def _statistics(report: Report) -> tuple[tuple[str, ...], list[tuple[str, Any]]]:
    keys = tuple(k for ks, _ in report.resampling.values() for k in ks)
    return keys, [stats for _, stats in report.resampling.values()]


def paired_bootstrap(reports: Mapping[str, Report], *, resamples: int = DEFAULT_RESAMPLES,
                     seed: int = DEFAULT_SEED) -> Comparison:
    """Compare the systems of `reports` (name -> report, the first the baseline): every
    report must score the same images with the same metrics."""
    _check(resamples, seed)
    if not reports:
        raise ValueError("paired_bootstrap needs at least one report")
    names = tuple(reports)
    first = reports[names[0]]
    keys, _ = _statistics(first)
    for name in names[1:]:
        other = reports[name]
        if other.image_ids != first.image_ids:
            raise ValueError(f"{name!r} scores other images than {names[0]!r}: compare "
                             "systems on the same images (the same references, one result "
                             "for each image)")
        if _statistics(other)[0] != keys:
            raise ValueError(f"{name!r} has other metrics than {names[0]!r}")
    samples = _core.bootstrap_resample([_statistics(reports[n])[1] for n in names],
                                       resamples, seed)
    estimates: dict[str, dict[str, Estimate]] = {}
    for name, by_key in zip(names, samples, strict=True):
        estimates[name] = {
            key: Estimate(reports[name].scores[key], *_core.bootstrap_interval(values))
            for key, values in zip(keys, by_key, strict=True)}
    differences = {
        name: {key: _difference(reports[name].scores[key], reports[names[0]].scores[key],
                                samples[s][k], samples[0][k])
               for k, key in enumerate(keys)}
        for s, name in enumerate(names) if s > 0}
    return Comparison(names, keys, estimates, differences, resamples, seed,
                      len(first.image_ids))


def _difference(score: float, baseline: float, samples: list[float],
                baseline_samples: list[float]) -> Difference:
    delta = score - baseline
    return Difference(delta, _core.paired_p_value(samples, baseline_samples, delta))


def confidence_intervals(report: Report, *, resamples: int = DEFAULT_RESAMPLES,
                         seed: int = DEFAULT_SEED) -> dict[str, Estimate]:
    """Each corpus score of `report` with its 95 % bootstrap interval."""
    return paired_bootstrap({"system": report}, resamples=resamples, seed=seed).estimates[
        "system"]


def compare(references: ReferencesSource, results: Mapping[str, ResultsSource]
            | Sequence[ResultsSource], metrics: Iterable[str] | None = None, *,
            resamples: int = DEFAULT_RESAMPLES, seed: int = DEFAULT_SEED,
            tokenize: bool = True, meteor_data: Any = None, spice: Any = None,
            progress: Any = None) -> Comparison:
    """Score each results file against `references` and compare them by paired bootstrap.

    `results`: name -> results (file, JSON, mapping), or a sequence of files named by
    their paths; the first is the baseline. Every results file must caption every
    reference image. Other arguments as `capeval.evaluate`.
    """
    named = dict(results) if isinstance(results, Mapping) else {
        str(r): r for r in results}
    if len(named) < 2:
        raise ValueError("compare needs two or more results (the first is the baseline)")
    metric_list = None if metrics is None else list(metrics)
    if metric_list is not None and "spice" in metric_list and spice is None:
        from capeval.spice import Spice

        spice = Spice(tokenize=tokenize)  # one for all systems: fails before any scoring
    refs = _as_references(references)  # loaded once for all systems
    reports = {name: evaluate(refs, source, metric_list, tokenize=tokenize,
                              meteor_data=meteor_data, spice=spice, progress=progress)
               for name, source in named.items()}
    return paired_bootstrap(reports, resamples=resamples, seed=seed)
