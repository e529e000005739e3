"""The paper's reference line: iLQG with the true model on every condition of a task
(`visuomotor ilqg TASK`, and the line of every comparison's curves)."""

from __future__ import annotations

from typing import Any

import numpy as np

from visuomotor import envs
from visuomotor.algorithms.ilqg import ilqg


def ilqg_reference(task_name: str, *, iterations: int = 50, conditions=None,
                   verbose: bool = False, ilqg_settings: dict | None = None,
                   **task_overrides) -> dict[str, Any]:
    """The "iLQG with the true model" line for learning-curve plots.

    Runs `ilqg` on every condition (or those in `conditions`) of
    `envs.make(task_name, **task_overrides)`. Returns a dict of plain Python values:
    final_distance (list per condition), mean_final_distance, success (per condition),
    cost / initial_cost (true total cost per condition), initial_distance, iterations, rollouts (per
    condition: deterministic rollouts, the samples-equivalent), rollouts_total,
    linearisations (per condition; each costs 2 (dX+dU) x substeps x T physics steps of
    finite differences, not counted as rollouts), seconds.
    """
    task = envs.make(task_name, **task_overrides)
    conds = list(range(task.num_conditions)) if conditions is None else list(conditions)
    agent = envs.make_agent(task)
    out: dict[str, Any] = {k: [] for k in (
        "final_distance", "initial_distance", "success", "cost", "initial_cost", "iterations",
        "rollouts", "linearisations", "seconds")}
    for c in conds:
        r = ilqg(task, c, iterations=iterations, agent=agent, verbose=verbose,
                 **(ilqg_settings or {}))
        out["final_distance"].append(float(r.final_distance))
        out["initial_distance"].append(float(r.distances[0]))
        out["success"].append(bool(r.final_distance < task.success_threshold))
        out["cost"].append(float(r.costs[-1]))
        out["initial_cost"].append(float(r.costs[0]))
        out["iterations"].append(int(r.iterations))
        out["rollouts"].append(int(r.rollouts))
        out["linearisations"].append(int(r.linearisations))
        out["seconds"].append(float(r.seconds))
    out["task"] = task_name
    out["conditions"] = conds
    out["horizon"] = task.T
    out["mean_final_distance"] = float(np.mean(out["final_distance"]))
    out["rollouts_total"] = int(sum(out["rollouts"]))
    return out
