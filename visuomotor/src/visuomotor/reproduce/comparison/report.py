"""The comparison's report: curves per task, the table of final values and wall times,
the sweeps, as results.json, report.md, figure4_controllers.png (the methods on
controllers, the paper's Figure 4) and figure5_networks.png (the methods on networks,
measured alone on the training and the held-out targets: Figure 5)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.reproduce.comparison.findings import findings, findings_markdown, seed_curves
from visuomotor.reproduce.comparison.spec import (
    Comparison,
    best_settings,
    final_distance,
    final_specs,
    run_metrics,
    setting_label,
    sweep_specs,
)


def _summary(comparison: Comparison, runs_dir: Path) -> dict[str, Any]:
    methods = {}
    for spec in final_specs(comparison, runs_dir):
        metrics, metric = run_metrics(runs_dir, spec), spec.method.metric
        entry = methods.setdefault(spec.method.label, {
            "setting": spec.setting_label, "metric": metric, "seeds": [], "final_distance": [],
            "wall_time": [], "seconds_per_iteration": [], "curves": [], "reached": [],
            "test_curves": [],
            "samples_per_iteration": spec.config.algorithm.samples_per_condition,
            "method": "gps" if spec.config.baseline.method == "none"
            else spec.config.baseline.method,
            "prior": spec.config.dynamics.prior})
        if not metrics:
            continue
        if metric == "policy_distance":
            entry["reached"].append(_reached(spec.config, metrics[-1]))
            if metrics[-1].get("policy_test_distance"):
                entry["test_curves"].append(_curve(metrics, "policy_test_distance"))
        conditions = len(metrics[0]["distance"])
        entry["seeds"].append(spec.seed)
        entry["final_distance"].append(final_distance(metrics, metric))
        entry["wall_time"].append(metrics[-1]["wall_time"])
        entry["seconds_per_iteration"].append(metrics[-1]["wall_time"] / len(metrics))
        entry["total_samples"] = metrics[-1]["samples_per_condition"] * conditions
        entry["curves"].append(_curve(metrics, metric))
    sweeps = []
    best = best_settings(comparison, runs_dir)
    by_setting: dict[tuple[str, str], list[float]] = {}
    for spec in sweep_specs(comparison):
        if spec.method.sweep and spec.seed in comparison.sweep_seeds:
            by_setting.setdefault((spec.method.label, spec.setting_label), []).append(
                final_distance(run_metrics(runs_dir, spec), spec.method.metric))
    for m in comparison.methods:
        for setting in m.settings() if m.sweep else []:
            sweeps.append({"method": m.label, "setting": setting_label(setting),
                           "final_distance": float(np.mean(
                               by_setting[(m.label, setting_label(setting))])),
                           "chosen": setting == best[m.slug]})
    return {"title": comparison.title, "task": comparison.task, "methods": methods,
            "sweeps": sweeps}


def _curve(metrics: list[dict[str, Any]], key: str) -> list[list[float]]:
    """[total samples over the training conditions, mean of `key`] per iteration."""
    conditions = len(metrics[0]["distance"])
    return [[m["samples_per_condition"] * conditions, float(np.mean(m[key]))]
            for m in metrics]


def _reached(config, last: dict[str, Any]) -> dict[str, int]:
    """How many training and held-out targets the network alone reached (within the
    task's success threshold) at the last iteration: the paper's Figure 5 question of
    the blind peg, does a network find the new holes too."""
    from visuomotor import envs

    threshold = envs.make(config.task, **config.task_options).success_threshold
    train = np.asarray(last["policy_distance"])
    new = np.asarray(last.get("policy_test_distance", []))
    return {"train": int(np.sum(train < threshold)), "train_of": len(train),
            "new": int(np.sum(new < threshold)), "new_of": len(new)}


def _reached_text(reached: list[dict[str, int]]) -> str:
    if not reached:
        return "—"
    return ", ".join(f"{r['train']}/{r['train_of']} · {r['new']}/{r['new_of']}"
                     for r in reached)


def write_report(comparisons: list[Comparison], out: Path, references: dict[str, Any],
                 seconds: float) -> dict[str, Any]:
    runs_dir = out / "runs"
    log = out / "invocations.jsonl"
    invocations = ([json.loads(line) for line in log.read_text().splitlines() if line]
                   if log.exists() else [{"seconds": seconds}])
    results = {"seconds": seconds, "seconds_all_invocations":
               sum(i["seconds"] for i in invocations), "invocations": len(invocations),
               "comparisons": {}}
    for c in comparisons:
        summary = _summary(c, runs_dir)
        ref = references.get(c.name)
        if ref is not None:
            summary["ilqg"] = {"final_distance": ref["mean_final_distance"],
                               "rollouts": ref.get("rollouts_total")}
        results["comparisons"][c.name] = summary
    results["findings"] = findings(results)
    (out / "results.json").write_text(json.dumps(results, indent=2))
    (out / "report.md").write_text(_markdown(results))
    plot_curves(results, out / "figure4_controllers.png", networks=False)
    plot_curves(results, out / "figure5_networks.png", networks=True)
    return results


#: Table words for each `compare.METRICS`.
MEASURED_ON = {"distance": "its samples", "policy_distance": "the network alone"}


def _mean_sd(values: list[float]) -> str:
    if not values:
        return "—"
    return f"{np.mean(values):.3f} ± {np.std(values):.3f}"


def _markdown(results: dict[str, Any]) -> str:
    lines = [f"Grid wall time: {results['seconds']:.0f} s this invocation, "
             f"{results['seconds_all_invocations']:.0f} s over all "
             f"{results['invocations']} invocations on this --out folder.", ""]
    for name, s in results["comparisons"].items():
        lines += [f"## {s['title']} (`{name}`, task {s['task']})", "",
                  "| method | setting | measured on | samples per iteration | final distance "
                  "(mean ± sd over seeds) | reached alone, training · new (each seed) | "
                  "seeds | total samples | wall time per run | per iteration |",
                  "| --- | --- | --- | ---: | --- | --- | ---: | ---: | ---: | ---: |"]
        for label, m in s["methods"].items():
            wall = f"{np.mean(m['wall_time']):.0f} s" if m["wall_time"] else "—"
            per = f"{np.mean(m['seconds_per_iteration']):.1f} s" if m["wall_time"] else "—"
            lines.append(f"| {label} | {m['setting']} | {MEASURED_ON[m['metric']]} | "
                         f"{m['samples_per_iteration']} | "
                         f"{_mean_sd(m['final_distance'])} | "
                         f"{_reached_text(m.get('reached', []))} | {len(m['seeds'])} | "
                         f"{m.get('total_samples', '—')} | {wall} | {per} |")
        if "ilqg" in s:
            lines.append(f"| iLQG, true model | — | its controllers | — | "
                         f"{s['ilqg']['final_distance']:.3f} | — "
                         f"| — | {s['ilqg']['rollouts']} noise-free | — | — |")
        if s["sweeps"]:
            lines += ["", "Sweeps (final distance, mean over the sweep seeds; * chosen):", "",
                      "| method | setting | final distance |", "| --- | --- | ---: |"]
            lines += [f"| {w['method']} | {w['setting']}{' *' if w['chosen'] else ''} | "
                      f"{w['final_distance']:.3f} |" for w in s["sweeps"]]
        lines.append("")
    return "\n".join(lines + findings_markdown(results.get("findings", [])))


def plot_curves(results: dict[str, Any], path: Path, *, networks: bool) -> None:
    """One panel per comparison, distance vs total samples, mean over seeds with the
    range shaded: the methods on controllers with iLQG's line dashed (`networks` False,
    Figure 4), or the methods on networks, each network alone on the training targets
    (solid) and the held-out ones (dotted; Figure 5). Comparisons without a method of
    the kind get no panel. Colours from tab20, its ten dark shades first: a grid has up
    to 14 methods and the default cycle of 10 would give two of them one colour."""
    from visuomotor.viz import _pyplot

    plt = _pyplot()
    kind = "policy_distance" if networks else "distance"
    items = [s for s in results["comparisons"].values()
             if any(m["metric"] == kind for m in s["methods"].values())]
    fig, axes = plt.subplots(1, max(len(items), 1), figsize=(5.5 * max(len(items), 1), 4.2),
                             squeeze=False)
    tab20 = plt.get_cmap("tab20").colors
    colours = tab20[0::2] + tab20[1::2]
    for ax, s in zip(axes[0], items, strict=False):
        for index, (label, m) in enumerate(s["methods"].items()):
            if m["metric"] != kind or not m["curves"]:
                continue
            colour = colours[index % len(colours)]
            _band(ax, m["curves"], colour, label + (", training" if networks else ""), "-")
            if networks and m.get("test_curves"):
                _band(ax, m["test_curves"], colour, label + ", new", ":")
        if "ilqg" in s and not networks:
            ax.axhline(s["ilqg"]["final_distance"], ls="--", color="k", lw=1,
                       label="iLQG, true model")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("total samples")
        ax.set_ylabel("distance of the network alone (m)" if networks
                      else "final distance (m)")
        ax.set_title(s["title"])
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    if not items:
        axes[0, 0].set_axis_off()
        axes[0, 0].text(0.5, 0.5, f"no method on {'networks' if networks else 'controllers'}",
                        ha="center", va="center")
    fig.suptitle("Figure 5: networks" if networks else "Figure 4: controllers")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _band(ax, curves: list, colour, label: str, style: str) -> None:
    """Mean over seeds of curves [(samples, value)...], the range shaded."""
    points = seed_curves(curves)
    xs, ys = points[0, :, 0], points[:, :, 1]
    ax.plot(xs, ys.mean(0), lw=2, label=label, color=colour, ls=style)
    ax.fill_between(xs, ys.min(0), ys.max(0), color=colour, alpha=0.15)
