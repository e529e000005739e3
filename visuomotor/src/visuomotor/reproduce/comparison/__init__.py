"""The paper's comparison with prior policy search methods (Figures 4-5), rerunnable:
what a comparison file says and the run configs it makes (`spec`; the file format is in
its docstring), running a grid (`run`: every sweep setting on the sweep seeds, each
method's best setting on every seed, serially or on Ray, resuming what was interrupted)
and its report (`report`: curves of the distance vs total samples with the
iLQG-with-the-true-model line, the table of final distances and wall times)."""

from visuomotor.reproduce.comparison.run import GridError, run_comparisons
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
    "GridError",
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
