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

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor import trajopt
from visuomotor.config import ExperimentConfig
from visuomotor.controllers import (
    InitialControllerSettings,
    LinearGaussianController,
    initial_controller,
)
from visuomotor.costs import (
    CostExpansion,
    CostInputs,
    SumCost,
    task_cost,
)
from visuomotor.dynamics import (
    GMMPrior,
    InitialState,
    LinearDynamics,
    fit_dynamics,
    fit_initial_state,
)
from visuomotor.envs import Observation, Task, make_agent
from visuomotor.sampling import SampleBatch, SerialSampler


@jax.jit
def _mean_expansion(cost: SumCost, x, u, ee, ee_jac) -> CostExpansion:
    """The cost as a quadratic in absolute (x, u), averaged over samples (x (N, T, dX), ...).

    Each sample's expansion is taken around that sample and re-centred to absolute
    coordinates before averaging (averaging expansions around different points would
    mix their origins).
    """
    def one(x, u, ee, ee_jac):
        return trajopt.absolute_expansion(cost.expand(CostInputs(x, u, ee, ee_jac)), x, u)

    expansions = jax.vmap(one)(x, u, ee, ee_jac)
    return jax.tree_util.tree_map(_mean_over_samples, expansions)


def _mean_over_samples(a: jax.Array) -> jax.Array:
    """Mean over the leading axis as one matrix-vector product: XLA on CPU reduces over a
    leading axis ~10x slower (4 ms vs 0.4 ms for the arm's (5, 100, 33, 33) Hessians)."""
    n = a.shape[0]
    return (jnp.full((n,), 1.0 / n, a.dtype) @ a.reshape(n, -1)).reshape(a.shape[1:])


def stage_timer(timings: dict[str, float]):
    """`timed(stage, fn, *args)`: fn(*args), its results waited for, its wall time added
    to timings[stage]."""
    def timed(stage, fn, *args):
        t = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        timings[stage] += time.perf_counter() - t
        return out

    return timed


def make_sampler(config: ExperimentConfig, task: Task, agent):
    """Serial sampling on `agent`, or Ray actors (rendering as `agent` does) when
    `sampling.workers` > 0."""
    s = config.sampling
    if s.workers < 0:
        raise ValueError(f"sampling.workers = {s.workers}: use 0 (serial) or more")
    if s.workers == 0:
        return SerialSampler(agent)
    from visuomotor.sampling import RaySampler

    return RaySampler(task, s.workers, s.ray_address or None,
                      image_size=getattr(agent, "image_size", None))


@dataclass
class ConditionState:
    """What one condition carries from iteration to iteration."""

    controller: LinearGaussianController
    eta: float = 1.0
    step_mult: float = 1.0
    prior: GMMPrior | None = None
    #: The previous iteration's fit (for the step-size rule).
    last: tuple[CostExpansion, LinearDynamics, InitialState, LinearGaussianController] | None = None


@dataclass
class TrainingState:
    iteration: int
    conditions: list[ConditionState]
    key: jax.Array
    samples_per_condition: int = 0
    wall_time: float = 0.0


class TrajectoryOptimization:
    """The controller-only learner of guided policy search, on one task."""

    def __init__(self, config: ExperimentConfig, task: Task) -> None:
        self.config = config
        self.task = task
        self.agent = make_agent(task, image_size=self.image_size())
        self.costs = [task_cost(task, c) for c in range(task.num_conditions)]
        self.sampler = make_sampler(config, task, self.agent)

    def image_size(self) -> tuple[int, int] | None:
        """Camera images to render with every sample (none: the controllers never look)."""
        return None

    def close(self) -> None:
        """Stop the sampler's workers, if any."""
        self.sampler.close()

    def initial_state(self) -> TrainingState:
        ic = self.config.initial_controller
        if ic.from_run:
            return TrainingState(iteration=0, conditions=self._conditions_of_run(ic.from_run),
                                 key=jax.random.PRNGKey(self.config.seed))
        settings = InitialControllerSettings(
            stiffness=ic.stiffness, velocity_stiffness=ic.velocity_stiffness,
            initial_variance=ic.initial_variance, final_weight=ic.final_weight)
        conditions = []
        for c in range(self.task.num_conditions):
            x0 = np.asarray(self.agent.reset(c).x)
            # The guessed double integrator has no gravity, but the peg hangs from a
            # passive wrist and loads the arm (~5 N m at the shoulder): with position
            # gains of ~1 N m/rad the "holding" controller would let the arm collapse
            # onto the table. Feed forward the torque that holds x0.
            if ic.demonstration:
                ctrl = self._demonstration(c)
            else:
                hold = self.agent.holding_torque(c) if ic.hold_torque else None
                ctrl = initial_controller(x0, self.task.dU, self.task.T, self.task.dt,
                                          settings, state_order=self.agent.actuated_state_order(),
                                          feedforward=hold)
            prior = None
            if self.config.dynamics.prior == "gmm":
                d = self.config.dynamics
                if not d.prior_strength > 0:
                    raise ValueError(f"dynamics.prior_strength = {d.prior_strength}: must be "
                                     f"> 0 (for no prior write dynamics.prior = 'none')")
                prior = GMMPrior(**d.mixture_settings(), seed=self.config.seed * 1000 + c)
            conditions.append(ConditionState(controller=ctrl, prior=prior))
        return TrainingState(iteration=0, conditions=conditions,
                             key=jax.random.PRNGKey(self.config.seed))

    def _conditions_of_run(self, folder: str) -> list[ConditionState]:
        """Another run's conditions at its last iteration (controllers, step sizes,
        dynamics priors), checked against this task."""
        from visuomotor.runs import Run

        state = Run(Path(folder)).load_checkpoint()
        if state is None:
            raise FileNotFoundError(f"initial_controller.from_run = {folder!r}: no "
                                    "checkpoint.pkl there. Fix: run that experiment first "
                                    "(visuomotor train) or correct the path.")
        conditions = state.conditions
        T, dX, dU = self.task.T, self.task.dX, self.task.dU
        shape = tuple(conditions[0].controller.K.shape) if conditions else None
        if len(conditions) != self.task.num_conditions or shape != (T, dU, dX):
            raise ValueError(f"initial_controller.from_run = {folder!r}: its "
                             f"{len(conditions)} controllers of shape {shape} do not fit "
                             f"task {self.task.name!r} ({self.task.num_conditions} "
                             f"conditions, K of shape {(T, dU, dX)}). Fix: start from a run "
                             "of the same task and horizon.")
        for cs in conditions:
            cs.last = None  # its fits belong to the other run's step-size history
        return conditions

    def _demonstration(self, c: int) -> LinearGaussianController:
        """Condition c's demonstration (iLQG by continuation, `algorithms.demonstrations`)."""
        from visuomotor.algorithms.demonstrations import DemonstrationSettings, cached_demonstration

        ic = self.config.initial_controller
        settings = DemonstrationSettings(stages=ic.demonstration_stages,
                                         iterations=ic.demonstration_iterations,
                                         track_position=ic.demonstration_track_position,
                                         variance=ic.initial_variance)
        return cached_demonstration(self.task, c, settings, agent=self.agent)

    #: The stages of an iteration, timed separately in `iterate`'s metrics["seconds"].
    STAGES = ("sampling", "cost", "gmm", "dynamics", "trajopt")

    def iterate(self, state: TrainingState) -> dict[str, Any]:
        """One iteration on every condition; updates `state` and returns its metrics.

        metrics["seconds"] holds the wall time of each of `STAGES` summed over conditions
        (each stage waits for its JAX results, so the time is its own) and the total.
        Conditions run one after another: running them on a thread pool was ~1.8x faster
        on 2 cores but deadlocked XLA's CPU thread pool inside EM."""
        start, timings, timed = self._start_iteration()
        record: dict[str, list[float]] = {k: [] for k in ("distance", "cost", "kl", "eta",
                                                          "step_mult", "exploration_sd")}
        state.key, *keys = jax.random.split(state.key, self.task.num_conditions + 1)
        for c, cs in enumerate(state.conditions):
            batch, expansion, dynamics, initial = self._sample_and_fit(c, cs, keys[c], timed)
            record["exploration_sd"].append(exploration_sd(cs.controller))
            result = timed("trajopt", self._step, cs, expansion, dynamics, initial)
            cs.last = (expansion, dynamics, initial, cs.controller)
            cs.controller, cs.eta = result.controller, float(result.eta)
            record["distance"].append(self._final_distance(c, batch))
            record["cost"].append(float(self._sample_cost(c, batch)))
            record["kl"].append(float(result.kl))
            record["eta"].append(cs.eta)
            record["step_mult"].append(cs.step_mult)
        return self._finish_iteration(state, start, timings, record)

    def _start_iteration(self) -> tuple[float, dict[str, float], Any]:
        """The iteration's start time, its stage times (all zero) and `stage_timer`'s
        function that adds to them."""
        timings = dict.fromkeys(self.STAGES, 0.0)
        return time.perf_counter(), timings, stage_timer(timings)

    def _finish_iteration(self, state: TrainingState, start: float,
                          timings: dict[str, float], record: dict[str, Any]) -> dict[str, Any]:
        """Count the iteration's samples and time, advance the iteration, and return its
        metrics: `record` plus iteration, samples per condition, stage times, wall time."""
        state.samples_per_condition += self.config.algorithm.samples_per_condition
        elapsed = time.perf_counter() - start
        state.wall_time += elapsed
        metrics = {"iteration": state.iteration,
                   "samples_per_condition": state.samples_per_condition,
                   **record, "seconds": timings | {"total": elapsed},
                   "wall_time": state.wall_time}
        state.iteration += 1
        return metrics

    def _fit_dynamics(self, cs: ConditionState, x, u) -> tuple[LinearDynamics, InitialState]:
        """Per-step linear dynamics (with the condition's prior, already updated with these
        samples) and the initial-state distribution."""
        reg = self.config.dynamics.regularization
        dynamics = fit_dynamics(x, u, cs.prior, reg)
        initial = fit_initial_state(x[:, 0], regularization=reg, diagonal=True)
        return dynamics, initial

    def _sample_and_fit(self, c: int, cs: ConditionState, key: jax.Array, timed):
        """Sample condition c's controller, expand the cost around the samples, update the
        prior and fit the dynamics: (batch, expansion, dynamics, initial state)."""
        cfg = self.config.algorithm
        batch = timed("sampling", self.sampler.sample, c, cs.controller,
                      cfg.samples_per_condition, key, cfg.noise_sigma)
        x, u = jnp.asarray(batch.x), jnp.asarray(batch.u)
        expansion = timed("cost", _mean_expansion, self.costs[c], x, u,
                          jnp.asarray(batch.ee), jnp.asarray(batch.ee_jac))
        if cs.prior is not None:
            timed("gmm", cs.prior.update, x, u)
        dynamics, initial = timed("dynamics", self._fit_dynamics, cs, x, u)
        if self.config.dynamics.source == "true_model":
            dynamics = timed("dynamics", self._true_dynamics, c, x, u, dynamics)
        return batch, expansion, dynamics, initial

    def _true_dynamics(self, c: int, x, u, fitted: LinearDynamics) -> LinearDynamics:
        """The ablation `dynamics.source = "true_model"`: MuJoCo's own linearisation
        around the samples' mean, with the fitted residual covariance (the spread the
        expected costs and the KL bound see)."""
        from visuomotor.envs.linearization import true_dynamics  # loads MuJoCo

        true = true_dynamics(self.task, c, np.asarray(x).mean(0), np.asarray(u).mean(0),
                             agent=self.agent)
        return LinearDynamics(F=true.F, f=true.f, cov=fitted.cov)

    def _epsilon(self, cs: ConditionState, expansion, dynamics, initial) -> float:
        """The KL bound kl_step * step_mult * T, after adapting the step multiplier."""
        cfg = self.config.algorithm
        if cs.last is not None:
            # Did the last step improve as much as its model predicted?
            last_cost, last_dynamics, last_initial, last_controller = cs.last
            return self._adapted_epsilon(cs, trajopt.improvement(
                last_controller, cs.controller, last_cost, last_dynamics, last_initial,
                expansion, dynamics, initial))
        return cfg.kl_step * cs.step_mult * self.task.T

    def _adapted_epsilon(self, cs: ConditionState, impr: trajopt.Improvement) -> float:
        """Scale the step multiplier by how the last step's improvement came out, and
        return the new bound kl_step * step_mult * T."""
        cfg = self.config.algorithm
        cs.step_mult = float(trajopt.new_step_mult(
            impr.predicted_impr, impr.actual_impr, cs.step_mult,
            cfg.min_step_mult, cfg.max_step_mult))
        return cfg.kl_step * cs.step_mult * self.task.T

    def _step(self, cs: ConditionState, expansion, dynamics, initial) -> trajopt.TrajOptResult:
        """Adapt the step multiplier, then solve LQR under the KL bound."""
        epsilon = self._epsilon(cs, expansion, dynamics, initial)
        return trajopt.optimize(expansion, dynamics, initial, cs.controller, epsilon, cs.eta)

    def _final_distance(self, c: int, batch: SampleBatch) -> float:
        """Mean over samples of the distance to the target at the last step."""
        return float(np.mean([
            self.task.distance(Observation(x=batch.x[i, -1], ee=batch.ee[i, -1],
                                           ee_jac=batch.ee_jac[i, -1], condition=c))
            for i in range(batch.num_samples)]))

    def _step_costs(self, c: int, batch: SampleBatch) -> jax.Array:
        """Condition c's per-step costs (N, T) of the batch's samples."""
        return step_costs(self.costs[c], *(jnp.asarray(a) for a in (
            batch.x, batch.u, batch.ee, batch.ee_jac)))

    def _sample_cost(self, c: int, batch: SampleBatch) -> float:
        """Mean over samples of the total cost of the trajectory."""
        return float(jnp.mean(jnp.sum(self._step_costs(c, batch), axis=1)))


@jax.jit
def step_costs(cost, x, u, ee, ee_jac) -> jax.Array:
    """Per-step costs (N, T) of N trajectories (x (N, T, dX), ...)."""
    return jax.vmap(lambda *a: cost.value(CostInputs(*a)))(x, u, ee, ee_jac)


def exploration_sd(controller) -> float:
    """The typical standard deviation of a controller's action noise: sqrt of the mean
    over steps and action dimensions of the diagonal of its covariance (a diagnostic:
    where it collapses, the samples stop telling the dynamics fit anything new)."""
    return float(jnp.sqrt(jnp.mean(jnp.diagonal(controller.cov, axis1=-2, axis2=-1))))
