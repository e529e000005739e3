"""Learning linear-Gaussian controllers under unknown dynamics (no neural network).

One iteration, per condition (Section 4 and Appendix A.3-A.4 of the paper):
1. sample N rollouts of the current controller;
2. expand the cost around each sample (averaged over samples);
3. update the GMM dynamics prior with the samples, fit time-varying linear dynamics
   and the initial-state distribution;
4. adapt the KL step from the improvement the last step predicted vs achieved;
5. LQR under KL(p || p_prev) <= kl_step * step_mult * T (dual search on eta).
"""

from __future__ import annotations

from typing import Any

import jax

from visuomotor import trajopt
from visuomotor.algorithms.base import Learner, TrainingState, exploration_sd
from visuomotor.algorithms.step_size import StepSizeRule
from visuomotor.config import ExperimentConfig
from visuomotor.envs import Task


class TrajectoryOptimization(Learner):
    """The controller-only learner of guided policy search, on one task."""

    STAGES = ("sampling", "cost", "gmm", "dynamics", "trajopt")

    def __init__(self, config: ExperimentConfig, task: Task) -> None:
        super().__init__(config, task)
        self.step_size = StepSizeRule.from_config(config, task.T)

    def iterate(self, state: TrainingState) -> dict[str, Any]:
        """One iteration on every condition; updates `state` and returns its metrics.

        metrics["seconds"] holds the wall time of each of `STAGES` summed over conditions
        (each stage waits for its JAX results, so the time is its own) and the total.
        Conditions run one after another: running them on a thread pool was ~1.8x faster
        on 2 cores but deadlocked XLA's CPU thread pool inside EM."""
        clock = self.start_iteration()
        record: dict[str, list[Any]] = {k: [] for k in ("distance", "cost", "kl", "eta",
                                                         "step_mult", "exploration_sd",
                                                         "trajopt_failed")}
        state.key, *keys = jax.random.split(state.key, self.task.num_conditions + 1)
        for c, cs in enumerate(state.conditions):
            fit = self.sample_and_fit(c, cs, keys[c], clock.timed)
            record["exploration_sd"].append(exploration_sd(cs.controller))
            # (its step size compares the last step, `cs.last`, with this fit)
            result = self.trajectory_step_or_none(state.iteration, c, clock.timed,
                                                  self.trajectory_step, cs, fit)
            cs.last = (fit.expansion, fit.dynamics, fit.initial, cs.controller)
            if result is not None:
                cs.controller, cs.eta = result.controller, float(result.eta)
            record["trajopt_failed"].append(result is None)
            record["distance"].append(self.final_distance(c, fit.batch))
            record["cost"].append(float(self.sample_cost(c, fit.batch)))
            record["kl"].append(float("nan") if result is None else float(result.kl))
            record["eta"].append(cs.eta)
            record["step_mult"].append(cs.step_mult)
        return self.finish_iteration(state, clock, record)

    def trajectory_step(self, cs, fit) -> trajopt.TrajOptResult:
        """Adapt the step multiplier, then solve LQR under KL(p || p_prev) <= epsilon."""
        epsilon = self.step_size.bound(cs, fit)
        return trajopt.optimize(fit.expansion, fit.dynamics, fit.initial, cs.controller,
                                epsilon, cs.eta)
