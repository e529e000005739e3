"""The comparison's files and runs: what a comparison file says (`load_comparison`),
the run configs of its sweeps and final seeds, and how a finished run scores.

A comparison file (`experiments/compare/<task>.toml`) names a task's shared settings
(`[base]`, keys as in any experiment file), the seeds, and the methods, each a set of
overrides of the base with, optionally, a sweep of its free parameters:

    [[methods]]
    label = "CEM, 20 samples"
    config = {baseline = {method = "cem"}, algorithm = {samples_per_condition = 20}}
    sweep = {"baseline.elite_fraction" = [0.1, 0.2, 0.4]}
"""

from __future__ import annotations

import copy
import dataclasses
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from visuomotor.config import ConfigError, ExperimentConfig, build, from_dict
from visuomotor.runs import Run

#: What a method's curve and final value measure: the distance of its samples (the
#: controllers' rollouts), or of its network alone (`metric = "policy_distance"`: guided
#: policy search's network, CEM's and RWR's on a network).
Metric = Literal["distance", "policy_distance"]
METRICS = get_args(Metric)


@dataclass(frozen=True)
class Method:
    """One [[methods]] table: overrides of the base (`config`, keys as in any
    experiment file) and, optionally, a sweep of dotted keys over values."""

    label: str
    config: dict[str, Any] = field(default_factory=dict)
    sweep: dict[str, list[Any]] = field(default_factory=dict)
    metric: Metric = "distance"

    @property
    def slug(self) -> str:
        return _slug(self.label)

    def settings(self) -> list[dict[str, Any]]:
        """Each point of the sweep as {dotted key: value} (one empty setting if none)."""
        points: list[dict[str, Any]] = [{}]
        for key, values in self.sweep.items():
            points = [p | {key: v} for p in points for v in values]
        return points


@dataclass(frozen=True)
class Comparison:
    """A comparison file, typed by `config.build` (every key below but `source`)."""

    name: str
    base: dict[str, Any]
    methods: tuple[Method, ...]
    #: The report's title (default: the name).
    title: str = ""
    seeds: tuple[int, ...] = (0, 1, 2)
    #: The seeds a sweep's settings are compared on (the best then runs on all seeds;
    #: default: the first seed).
    sweep_seeds: tuple[int, ...] = ()
    #: Draw the line of iLQG with the true model.
    ilqg_reference: bool = True
    ilqg_iterations: int = 25
    #: The file it was read from (not a key of the file).
    source: str = ""

    @property
    def task(self) -> str:
        return self.base["task"]


@dataclass(frozen=True)
class RunSpec:
    comparison: str
    method: Method
    setting: dict[str, Any]
    seed: int
    config: ExperimentConfig

    @property
    def setting_label(self) -> str:
        return setting_label(self.setting)


def setting_label(setting: dict[str, Any]) -> str:
    """'elite_fraction 0.2, ...' (the last part of each dotted key), or '-' for none."""
    return ", ".join(f"{k.split('.')[-1]} {v}" for k, v in setting.items()) or "-"


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "_", text.lower()).strip("_")


def load_comparison(path: str | Path) -> Comparison:
    """Read and check a comparison file: every method's every setting must make a valid
    experiment config (errors name the file, the method and the key)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found. Fix: pass files from "
                          "experiments/compare/") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML: {error}") from None
    if "source" in raw:
        raise ConfigError(f"{path}: unknown key source. Fix: leave it out (it is where the "
                          "file was read from).")
    comparison = build(Comparison, raw, str(path))
    methods, seeds = comparison.methods, comparison.seeds
    for i, method in enumerate(methods):
        for key, values in method.sweep.items():
            if not isinstance(values, list) or not values:
                raise ConfigError(f"{path}: methods[{i}] ({method.label!r}): sweep.{key} "
                                  "must be a non-empty list of values")
    if len({m.slug for m in methods}) != len(methods):
        raise ConfigError(f"{path}: two methods share a label. Fix: label each differently.")
    comparison = dataclasses.replace(
        comparison, title=comparison.title or comparison.name,
        sweep_seeds=comparison.sweep_seeds or seeds[:1], source=str(path))
    if not set(comparison.sweep_seeds) <= set(seeds):
        raise ConfigError(f"{path}: sweep_seeds {list(comparison.sweep_seeds)} must be "
                          f"among seeds {list(seeds)}")
    for method in methods:  # fail now, not hours into the grid
        for setting in method.settings():
            run_config(comparison, method, setting, seeds[0])
    return comparison


def only_seeds(comparison: Comparison, seeds: list[int]) -> Comparison:
    """The comparison on `seeds` alone (its sweeps on those of its sweep seeds among
    them, else on the first)."""
    sweep = tuple(s for s in comparison.sweep_seeds if s in seeds) or tuple(seeds[:1])
    return dataclasses.replace(comparison, seeds=tuple(seeds), sweep_seeds=sweep)


def only_methods(comparison: Comparison, patterns: list[str]) -> Comparison:
    """The comparison's methods whose label contains one of `patterns` (any case)."""
    wanted = [p.lower() for p in patterns]
    kept = tuple(m for m in comparison.methods if any(p in m.label.lower() for p in wanted))
    if not kept:
        raise ConfigError(f"{comparison.source}: no method's label contains any of "
                          f"{', '.join(map(repr, patterns))}. Its methods: "
                          f"{'; '.join(m.label for m in comparison.methods)}")
    return dataclasses.replace(comparison, methods=kept)


def _set_dotted(tree: dict[str, Any], key: str, value: Any) -> None:
    *parents, leaf = key.split(".")
    for p in parents:
        tree = tree.setdefault(p, {})
    tree[leaf] = value


def _merge(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def run_config(comparison: Comparison, method: Method, setting: dict[str, Any],
               seed: int) -> ExperimentConfig:
    """The experiment of one method's setting and seed; its name is its run folder
    (comparison/method/setting/seed)."""
    raw = _merge(comparison.base, method.config)
    for key, value in setting.items():
        _set_dotted(raw, key, value)
    setting_slug = _slug("_".join(f"{k.split('.')[-1]}_{v}" for k, v in setting.items()))
    raw["name"] = "/".join(p for p in (comparison.name, method.slug, setting_slug,
                                       f"seed{seed}") if p)
    raw["seed"] = seed
    return from_dict(raw, source=f"{comparison.source} [{method.label}]")


def sweep_specs(comparison: Comparison) -> list[RunSpec]:
    """Every setting of every method on the sweep seeds (all seeds for a method without a
    sweep: it has nothing to choose)."""
    specs = []
    for m in comparison.methods:
        seeds = comparison.sweep_seeds if m.sweep else comparison.seeds
        for setting in m.settings():
            specs += [RunSpec(comparison.name, m, setting, s,
                              run_config(comparison, m, setting, s)) for s in seeds]
    return specs


def final_distance(metrics: list[dict[str, Any]], metric: str = "distance") -> float:
    """Mean over conditions of the last iteration's distance (`metric`)."""
    return float(np.mean(metrics[-1][metric])) if metrics else float("inf")


def run_metrics(runs_dir: Path, spec: RunSpec) -> list[dict[str, Any]]:
    """The metrics of a spec's run (empty if it has not started)."""
    return Run(runs_dir / spec.config.name).metrics()


def best_settings(comparison: Comparison, runs_dir: Path) -> dict[str, dict[str, Any]]:
    """Each method's setting with the lowest final distance, mean over the sweep seeds."""
    scores: dict[str, dict[str, list[float]]] = {}
    settings: dict[tuple[str, str], dict[str, Any]] = {}
    for spec in sweep_specs(comparison):
        if spec.seed not in comparison.sweep_seeds:
            continue
        key = json.dumps(spec.setting, sort_keys=True)
        settings[(spec.method.slug, key)] = spec.setting
        scores.setdefault(spec.method.slug, {}).setdefault(key, []).append(
            final_distance(run_metrics(runs_dir, spec), spec.method.metric))
    return {slug: settings[(slug, min(by, key=lambda k: np.mean(by[k])))]
            for slug, by in scores.items()}


def final_specs(comparison: Comparison, runs_dir: Path) -> list[RunSpec]:
    """Each method's best setting on every seed."""
    best = best_settings(comparison, runs_dir)
    return [RunSpec(comparison.name, m, best[m.slug], s,
                    run_config(comparison, m, best[m.slug], s))
            for m in comparison.methods for s in comparison.seeds]
