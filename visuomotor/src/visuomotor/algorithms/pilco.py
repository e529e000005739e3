"""PILCO (Deisenroth & Rasmussen 2011) on the paper's tasks, optimising the same
time-varying linear-Gaussian controllers as guided policy search.

One iteration: sample N rollouts of each condition's controller; fit GP dynamics
(`baselines.pilco.gp`) to the transitions of every rollout so far, all conditions
pooled (the dynamics are the same; at most `gp_points` of them, drawn at random);
then, per condition, minimise the expected cost of the controller's mean (K_t, k_t)
under the GP's moment-matched long-term prediction (`baselines.pilco.propagation`)
with L-BFGS on its exact gradient. The controller's covariance, its exploration, is
kept as it started.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.algorithms.base import (
    Learner,
    TrainingState,
)
from visuomotor.baselines.pilco.gp import GPHyperparameters, fit_gp
from visuomotor.baselines.pilco.lbfgs import lbfgs
from visuomotor.baselines.pilco.propagation import controller_objective
from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics import fit_initial_state


@dataclass
class PILCOState(TrainingState):
    """Also every rollout so far (x, u per condition and iteration) and the GP's last
    hyperparameters (each fit starts from them)."""

    rollouts: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    hyper: GPHyperparameters | None = None


class PILCO(Learner):
    STAGES = ("sampling", "gp", "policy")

    def initial_state(self) -> PILCOState:
        state = super().initial_state()
        return PILCOState(**vars(state))

    def gp_inputs(self) -> np.ndarray:
        """Indices into [x; u] that the GP sees: all but `baseline.gp_exclude` (e.g. the
        swimmer's position, which its dynamics do not depend on)."""
        dX, dU = self.task.dX, self.task.dU
        excluded = set(self.config.baseline.gp_exclude)
        if not excluded <= set(range(dX)):
            raise ValueError(f"baseline.gp_exclude = {sorted(excluded)}: state indices must "
                             f"be in 0..{dX - 1}")
        return np.array([i for i in range(dX + dU) if i not in excluded])

    def iterate(self, state: PILCOState) -> dict[str, Any]:
        clock = self.start_iteration()
        timed = clock.timed
        record: dict[str, list[float]] = {k: [] for k in (
            "distance", "cost", "kl", "eta", "step_mult", "predicted_cost_before",
            "predicted_cost")}
        state.key, gp_key, *keys = jax.random.split(state.key, self.task.num_conditions + 2)
        batches = []
        for c, cs in enumerate(state.conditions):
            batch = self.sample(c, cs.controller, keys[c], timed)
            batches.append(batch)
            state.rollouts.append((batch.x, batch.u))
            record["distance"].append(self.final_distance(c, batch))
            record["cost"].append(float(self.sample_cost(c, batch)))
        gp = timed("gp", self._fit_gp, state, gp_key)
        inputs = jnp.asarray(self.gp_inputs())
        for c, (cs, batch) in enumerate(zip(state.conditions, batches, strict=True)):
            K, k, before, after = timed("policy", self._optimise, c, cs.controller, gp,
                                        inputs, batch)
            cs.controller = LinearGaussianController.from_covariance(K, k, cs.controller.cov)
            # the GP's expected cost of the controller before and after its optimisation
            record["predicted_cost_before"].append(float(before))
            record["predicted_cost"].append(float(after))
            for key, value in (("kl", float("nan")), ("eta", float("nan")), ("step_mult", 1.0)):
                record[key].append(value)
        return self.finish_iteration(state, clock,
                                     record | {"gp_points": int(gp.inputs.shape[0])})

    def _fit_gp(self, state: PILCOState, key):
        """GP on (at most gp_points) transitions of all rollouts so far."""
        b = self.config.baseline
        inputs = self.gp_inputs()
        xs = np.concatenate([x[:, :-1] for x, _ in state.rollouts]).reshape(-1, self.task.dX)
        us = np.concatenate([u[:, :-1] for _, u in state.rollouts]).reshape(-1, self.task.dU)
        nxt = np.concatenate([x[:, 1:] for x, _ in state.rollouts]).reshape(-1, self.task.dX)
        z = np.concatenate([xs, us], axis=1)[:, inputs]
        changes = nxt - xs
        if len(z) > b.gp_points:
            pick = np.asarray(jax.random.choice(key, len(z), (b.gp_points,), replace=False))
            z, changes = z[pick], changes[pick]
        gp = fit_gp(z, changes, steps=b.gp_steps, initial=state.hyper)
        state.hyper = gp.hyper
        return gp

    def _optimise(self, c: int, controller, gp, inputs, batch):
        """Minimise the expected cost over (K, k) from the current controller's: the new
        (K, k) and the expected cost before and after."""
        x, ee, jac = (jnp.asarray(a) for a in (batch.x, batch.ee, batch.ee_jac))
        initial = fit_initial_state(x[:, 0], regularization=1e-6)
        data = (gp, inputs, controller.cov, initial.mean, initial.cov, self.costs[c], x, ee,
                jac)
        start = (controller.K, controller.k)
        (K, k), after = lbfgs(controller_objective, start, self.config.baseline.policy_steps,
                              *data)
        return K, k, _objective(start, *data), after


_objective = jax.jit(controller_objective)
