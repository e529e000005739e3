"""Evaluating a run's final controllers: their mean (no noise) and noisy samples as the
learner draws them, per condition, with the task's success test. The learner's own
metrics are means over its noisy samples, which hide how well the controller itself
does (on the cube, the noise-free controllers insert the block where the noisy samples'
mean distance is still 3-10 cm).
"""

from __future__ import annotations

from dataclasses import dataclass

import jax

from visuomotor.controllers import LinearGaussianController
from visuomotor.envs import Observation, Task, make_agent
from visuomotor.runs import Run
from visuomotor.sampling import sample


@dataclass(frozen=True)
class ConditionResult:
    condition: int
    mean_distance: float  # the controller's mean, no noise
    noisy_distances: tuple[float, ...]
    mean_success: bool
    noisy_successes: int


def final_observation(batch, i: int, condition: int) -> Observation:
    return Observation(x=batch.x[i, -1], ee=batch.ee[i, -1], ee_jac=batch.ee_jac[i, -1],
                       condition=condition)


def evaluate_controllers(run: Run, task: Task, samples: int = 5,
                         seed: int = 0) -> list[ConditionResult]:
    """Each saved controller of `run` on its condition of `task`: once without noise,
    `samples` times with its own noise (the run's noise smoothing)."""
    config = run.config()
    agent = make_agent(task)
    results = []
    try:
        for c in range(task.num_conditions):
            path = run.path / "controllers" / f"condition_{c}.npz"
            if not path.exists():
                raise FileNotFoundError(f"{path}: no controller saved for condition {c}. "
                                        "Fix: evaluate a run that finished an iteration.")
            controller = LinearGaussianController.load(path)
            clean = sample(agent, c, controller, 1, jax.random.PRNGKey(seed), noisy=False)
            noisy = sample(agent, c, controller, samples, jax.random.PRNGKey(seed + 1 + c),
                           noise_sigma=config.algorithm.noise_sigma)
            mean_obs = final_observation(clean, 0, c)
            noisy_obs = [final_observation(noisy, i, c) for i in range(samples)]
            results.append(ConditionResult(
                condition=c, mean_distance=task.distance(mean_obs),
                noisy_distances=tuple(task.distance(o) for o in noisy_obs),
                mean_success=task.success(mean_obs),
                noisy_successes=sum(task.success(o) for o in noisy_obs)))
    finally:
        agent.close()
    return results


@dataclass(frozen=True)
class NetworkResult:
    """The network alone (its mean, no noise) on one condition."""

    group: str  # "train", "new" (held-out position) or a distractor scene
    condition: int  # in the training task for "train", else in its test split
    distance: float
    success: bool


def condition_groups(task: Task) -> list[str]:
    """The group of each held-out condition: its scene if it has distractors, else "new"
    for a target position not trained on, "train" for one that was."""
    trained = {tuple(c.hole_pos) for c in task.conditions}
    return [c.scene if c.scene != "plain" else
            ("train" if tuple(c.hole_pos) in trained else "new")
            for c in task.test_conditions]


def evaluate_network(policy, task: Task, inputs, *, target_of=None,
                     image_size: int | None = None) -> list[NetworkResult]:
    """`policy`'s mean alone on every training and held-out condition of `task`.

    `target_of(obs, task, c)` gives the target points a full-state network sees (default:
    the condition's true ones); `image_size` makes the agents render (a visuomotor
    network, or a pose estimator in `target_of`)."""
    from visuomotor.gps import network_alone

    size = None if image_size is None else (image_size, image_size)
    splits = [(task, ["train"] * task.num_conditions)]
    if task.test_conditions:
        splits.append((task.test_split(), condition_groups(task)))
    results = []
    for split, groups in splits:
        agent = make_agent(split, image_size=size)
        try:
            for c, group in enumerate(groups):
                sees = None if target_of is None else (
                    lambda obs, split=split, c=c: target_of(obs, split, c))
                last = network_alone(policy, agent, c, inputs, split, sees)
                results.append(NetworkResult(group, c, split.distance(last),
                                             split.success(last)))
        finally:
            agent.close()
    return results


def success_by_group(results: list[NetworkResult]) -> dict[str, tuple[int, int]]:
    """{group: (successes, conditions)} in the order the groups first appear."""
    table: dict[str, list[int]] = {}
    for r in results:
        wins, total = table.setdefault(r.group, [0, 0])
        table[r.group] = [wins + r.success, total + 1]
    return {g: (w, n) for g, (w, n) in table.items()}
