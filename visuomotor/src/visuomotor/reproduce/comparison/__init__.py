"""The paper's comparison with prior policy search methods (Figures 4-5), rerunnable:
the files and runs (`spec`), running a grid (`run`), its report (`report`).

A comparison file (`experiments/compare/<task>.toml`) names a task's shared settings
(`[base]`, keys as in any experiment file), the seeds, and the methods, each a set of
overrides of the base with, optionally, a sweep of its free parameters:

    [[methods]]
    label = "CEM, 20 samples"
    config = {baseline = {method = "cem"}, algorithm = {samples_per_condition = 20}}
    sweep = {"baseline.elite_fraction" = [0.1, 0.2, 0.4]}

`run_comparisons` trains every setting of every sweep on the sweep seeds, picks each
method's best setting (the lowest final distance, mean over those seeds and the
conditions), trains it on the remaining seeds, and writes the report: curves of the
distance vs total samples (mean and range over seeds), the iLQG-with-the-true-model
line, and a table of final distances and wall times. Every run is an ordinary run
folder (`visuomotor train` would make the same): finished runs are skipped and
interrupted ones resumed, so the same command continues a grid. With `ray=True` the
runs go to Ray workers, one core each.
"""

from visuomotor.reproduce.comparison.run import run_comparisons
from visuomotor.reproduce.comparison.spec import (
    Comparison,
    Method,
    RunSpec,
    best_settings,
    final_distance,
    final_specs,
    load_comparison,
    only_methods,
    only_seeds,
    run_config,
    run_metrics,
    setting_label,
    sweep_specs,
)

__all__ = [
    "Comparison",
    "Method",
    "RunSpec",
    "best_settings",
    "final_distance",
    "final_specs",
    "load_comparison",
    "only_methods",
    "only_seeds",
    "run_comparisons",
    "run_config",
    "run_metrics",
    "setting_label",
    "sweep_specs",
]
