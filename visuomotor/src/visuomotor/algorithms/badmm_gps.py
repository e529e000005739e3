"""BADMM guided policy search (Section 4 and Appendix A.1 of the paper).

One iteration, on top of the controller-only learner's sampling and fitting:
1. per condition: sample the controller, expand the cost, fit the dynamics (as
   `TrajectoryOptimization`);
2. per condition, the trajectory step: LQR on c + lambda_t^T u - nu_t log pi (pi the
   network linearised around this condition's samples) under KL(p || p_prev) <= epsilon;
3. the policy step: the network is fitted to every new controller's mean action at the
   samples' states, weighted by the controller's precision; its covariance is the inverse
   of the mean precision;
4. per condition, the dual step on lambda_t and the nu_t schedule, from the new
   controller's state-action marginals and the re-linearised network;
5. the network alone (its mean, no controller, no noise) is rolled out on every training
   condition and on every held-out (test) condition of the task.

The network sees the full state (observation = x), as in the paper's simulated
experiments.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from visuomotor import gps, trajopt
from visuomotor.algorithms.trajectory_only import (
    ConditionState,
    TrainingState,
    TrajectoryOptimization,
    stage_timer,
)
from visuomotor.config import ExperimentConfig
from visuomotor.envs import Observation, Task, rollout
from visuomotor.policy import (
    GaussianPolicy,
    TrainingSettings,
    covariance_from_precisions,
    fit,
    weighted_loss,
)


@functools.cache
def _compiled_mean(graphdef: nnx.GraphDef):
    """The policy's mean as one compiled call per step of a rollout."""
    return jax.jit(lambda params, x: nnx.merge(graphdef, params).mean(x))


@dataclass
class GPSState(TrainingState):
    """The controller learner's state, plus the network and each condition's duals."""

    policy: GaussianPolicy | None = None
    #: Per condition: lambda (T, dU) and nu (T,).
    duals: list[tuple[jax.Array, jax.Array]] | None = None


class BADMMGPS(TrajectoryOptimization):
    """Guided policy search with BADMM duals, on one task."""

    STAGES = (*TrajectoryOptimization.STAGES, "policy", "evaluation")

    def __init__(self, config: ExperimentConfig, task: Task) -> None:
        super().__init__(config, task)
        g = config.gps
        self.training = TrainingSettings(steps=g.train_steps, batch_size=g.batch_size,
                                         learning_rate=g.learning_rate,
                                         weight_decay=g.weight_decay, seed=config.seed)
        # The held-out conditions, on which only the network is ever run.
        self.test_task = task.test_split() if task.test_conditions else None
        self.test_agent = self.test_task.make_agent() if self.test_task else None

    def initial_state(self) -> GPSState:
        base = super().initial_state()
        g = self.config.gps
        policy = GaussianPolicy.mlp(self.task.dX, self.task.dU, tuple(g.hidden),
                                    activation=g.activation, seed=self.config.seed)
        T, dU = self.task.T, self.task.dU
        duals = [(jnp.zeros((T, dU)), jnp.full(T, g.nu_initial))
                 for _ in range(self.task.num_conditions)]
        return GPSState(iteration=base.iteration, conditions=base.conditions, key=base.key,
                        policy=policy, duals=duals)

    def iterate(self, state: GPSState) -> dict[str, Any]:
        cfg = self.config.algorithm
        start = time.perf_counter()
        timings = dict.fromkeys(self.STAGES, 0.0)
        state.key, *keys = jax.random.split(state.key, self.task.num_conditions + 1)
        timed = stage_timer(timings)
        samples, results, record = [], [], {k: [] for k in ("distance", "kl", "eta")}
        for c, cs in enumerate(state.conditions):
            batch, expansion, dynamics, initial = self._sample_and_fit(c, cs, keys[c], timed)
            result = timed("trajopt", self._trajectory_step, state, c, expansion,
                           dynamics, initial, jnp.asarray(batch.x))
            cs.last = (expansion, dynamics, initial, cs.controller)
            cs.controller, cs.eta = result.controller, float(result.eta)
            samples.append(batch)
            results.append(result)
            record["distance"].append(self._final_distance(c, batch))
            record["kl"].append(float(result.kl))
            record["eta"].append(cs.eta)

        t = time.perf_counter()
        losses = self._policy_step(state.policy, state.conditions, samples)
        for c, (batch, result) in enumerate(zip(samples, results, strict=True)):
            self._update_duals(state, c, jnp.asarray(batch.x), result)
        timings["policy"] = time.perf_counter() - t

        t = time.perf_counter()
        policy_distance = [self._policy_distance(state.policy, self.agent, self.task, c)
                           for c in range(self.task.num_conditions)]
        policy_test_distance = [] if self.test_task is None else [
            self._policy_distance(state.policy, self.test_agent, self.test_task, c)
            for c in range(self.test_task.num_conditions)]
        timings["evaluation"] = time.perf_counter() - t

        state.samples_per_condition += cfg.samples_per_condition
        elapsed = time.perf_counter() - start
        state.wall_time += elapsed
        metrics = {"iteration": state.iteration,
                   "samples_per_condition": state.samples_per_condition, **record,
                   "policy_distance": policy_distance,
                   "policy_test_distance": policy_test_distance,
                   "policy_loss": list(losses),
                   "nu_mean": [float(jnp.mean(nu)) for _, nu in state.duals or []],
                   "seconds": timings | {"total": elapsed}, "wall_time": state.wall_time}
        state.iteration += 1
        return metrics

    def _trajectory_step(self, state: GPSState, c: int, expansion, dynamics, initial, x):
        """BADMM's: LQR on c + lambda^T u - nu log pi under KL(p || p_prev) <= epsilon."""
        cs = state.conditions[c]
        lam, nu = state.duals[c]
        cost = gps.trajectory_cost(trajopt.quadratic_cost(expansion), lam, nu,
                                   self._linearize(state.policy, x))
        epsilon = self._epsilon(cs, expansion, dynamics, initial)
        return trajopt.optimize_augmented(cost, dynamics, initial, cs.controller, epsilon,
                                          cs.eta, nu)

    def _update_duals(self, state: GPSState, c: int, x, result) -> None:
        """BADMM's dual step and nu schedule, from the new controller's marginals and the
        network (just trained) linearised around the condition's samples."""
        cs, (lam, nu) = state.conditions[c], state.duals[c]
        linear_policy = self._linearize(state.policy, x)
        d_x = self.task.dX
        controller_mean = result.mu[:, d_x:]
        policy_mean = (jnp.einsum("tux,tx->tu", linear_policy.K, result.mu[:, :d_x])
                       + linear_policy.k)
        kl = trajopt.controller_kl_per_step(cs.controller, linear_policy, result.mu,
                                            result.sigma)
        state.duals[c] = (gps.dual_step(lam, nu, controller_mean, policy_mean,
                                        self.config.gps.alpha), gps.update_nu(nu, kl))

    @staticmethod
    def _linearize(policy: GaussianPolicy, x: jax.Array):
        mean = policy.mean(x).astype(jnp.float64)
        return gps.linearize_policy(x, mean, policy.cov.get_value())

    def _policy_step(self, policy: GaussianPolicy, conditions: list[ConditionState],
                     samples) -> tuple[float, float]:
        """Fit the network to every controller's mean at its samples' states, weighted
        by the controller's precision; set its covariance in closed form. Returns the
        weighted loss on all pairs before and after."""
        obs, targets, precisions = [], [], []
        for cs, batch in zip(conditions, samples, strict=True):
            K, k = np.asarray(cs.controller.K), np.asarray(cs.controller.k)
            x = batch.x  # (N, T, dX)
            obs.append(x.reshape(-1, x.shape[-1]))
            targets.append((np.einsum("tux,ntx->ntu", K, x) + k[None]).reshape(-1, k.shape[-1]))
            precision = np.asarray(cs.controller.inv_cov)
            precisions.append(np.broadcast_to(precision[None], (x.shape[0], *precision.shape))
                              .reshape(-1, *precision.shape[1:]))
        pairs = (jnp.asarray(np.concatenate(obs)), jnp.asarray(np.concatenate(targets)),
                 jnp.asarray(np.concatenate(precisions)))
        before = float(weighted_loss(policy, *pairs)) if bool(policy.normalized.get_value()) \
            else float("nan")  # (a first fit sets the normalisation: no "before" yet)
        fit(policy, *pairs, self.training)
        policy.cov.set_value(covariance_from_precisions(pairs[2]))
        return before, float(weighted_loss(policy, *pairs))

    @staticmethod
    def _policy_distance(policy: GaussianPolicy, agent, task: Task, condition: int) -> float:
        """Final distance to the target of the network's mean action, without noise (no
        controller involved), on `task`'s condition."""
        graphdef, params = nnx.split(policy)
        mean = _compiled_mean(graphdef)
        out = rollout(agent, lambda t, obs: np.asarray(mean(params, obs.x), np.float64),
                      condition)
        last = Observation(x=out.X[-1], ee=out.EE[-1], ee_jac=out.EE_JAC[-1],
                           condition=condition)
        return float(task.distance(last))


class MDGPS(BADMMGPS):
    """Mirror-descent guided policy search (Montgomery & Levine 2016, the variant the
    same group and most users prefer): no duals; the trajectory step bounds the KL to
    the network linearised around the condition's samples instead of to the previous
    controller, min E_p[c] s.t. KL(p || pi) <= epsilon, and the policy step is the same.
    The first iteration, before the network has been trained, bounds the KL to the
    previous controller."""

    def _trajectory_step(self, state: GPSState, c: int, expansion, dynamics, initial, x):
        cs = state.conditions[c]
        epsilon = self._epsilon(cs, expansion, dynamics, initial)
        anchor = (cs.controller if state.iteration == 0
                  else self._linearize(state.policy, x))
        return trajopt.optimize(expansion, dynamics, initial, anchor, epsilon, cs.eta)

    def _update_duals(self, state: GPSState, c: int, x, result) -> None:
        pass  # mirror descent has no duals
