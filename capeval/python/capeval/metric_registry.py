"""The metrics capeval computes, as the Rust core declares them.

A metric's name, official result keys and display names are written once, in the core's
`Metric` enum (crates/core/src/evaluate.rs), or for SPICE (the official jar's) in
`EXTERNAL` here; the bindings publish the core's as `capeval._core.METRICS` and this
module is how Python reads them: the metric classes
(`capeval.metrics`), the reports (`capeval.evaluation.DISPLAY_NAMES`), compat and the
server all derive their tables from it, in report order.
"""

from __future__ import annotations

from dataclasses import dataclass

from capeval import _core


@dataclass(frozen=True)
class MetricInfo:
    """What capeval calls one metric and its results (fields in the order of the core's
    `(name, keys, display_names, scorer)` rows)."""

    #: The name the core and `evaluate(metrics=...)` use ("cider_d").
    name: str
    #: Official result keys, as pycocoevalcap reports them ("CIDEr").
    keys: tuple[str, ...]
    #: How reports show each key, in the order of `keys` ("CIDEr-D").
    display_names: tuple[str, ...]
    #: The pycocoevalcap scorer class the metric reproduces ("Cider").
    scorer: str


#: The metrics the Rust core computes, in report order.
CORE: tuple[MetricInfo, ...] = tuple(MetricInfo(*row) for row in _core.METRICS)
#: Metrics computed outside the core, after the core's in reports: SPICE, by the official
#: Java jar (`capeval.spice`; opt-in, as it needs Java and CoreNLP).
EXTERNAL: tuple[MetricInfo, ...] = (MetricInfo("spice", ("SPICE",), ("SPICE",), "Spice"),)
#: Every metric, in report order.
METRICS: tuple[MetricInfo, ...] = CORE + EXTERNAL
#: Their names, in report order.
NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
#: The names of the core's metrics (what `evaluate` computes by default).
CORE_NAMES: tuple[str, ...] = tuple(m.name for m in CORE)
#: Every result key, metric after metric in report order.
KEYS: tuple[str, ...] = tuple(k for m in METRICS for k in m.keys)
#: The display name of each result key, in the order of `KEYS`.
DISPLAY_NAMES: dict[str, str] = {
    key: shown for m in METRICS for key, shown in zip(m.keys, m.display_names, strict=True)
}

_BY_NAME = {m.name: m for m in METRICS}


def info(name: str) -> MetricInfo:
    """The metric called `name` (a name of `NAMES`, exactly); KeyError otherwise."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"no metric {name!r}: capeval computes {', '.join(NAMES)}") from None
