"""BADMM guided policy search (Section 4 and Appendix A.1 of the paper), and on the same
loop mirror descent (`MDGPS`) and dual gradient descent (`DualGradientGPS`, Section 6.1).

One iteration, on top of the controller-only learner's sampling and fitting:
1. per condition: sample the controller, expand the cost, fit the dynamics (as
   `TrajectoryOptimization`);
2. per condition, the trajectory step: LQR on c + lambda_t^T u - nu_t log pi (pi the
   network linearised around this condition's samples, with the GMM prior of
   `gps.PolicyPrior`) under KL(p || p_prev) <= epsilon, p_prev the controller that drew
   the samples;
3. the policy step: the network is fitted to every new controller's mean action at the
   samples' states, weighted by the controller's precision; its covariance is the inverse
   of the mean precision;
4. per condition, the dual step on lambda_t and the nu_t schedule, from the new
   controller's state-action marginals and the re-linearised network;
   (steps 2-4 are repeated `[gps] inner_iterations` times on the same samples)
5. the network alone (its mean, no controller, no noise) is rolled out on every training
   condition and on every held-out (test) condition of the task.

The network sees the full state (observation = x), as in the paper's simulated
experiments, or with `[gps] network = "visuomotor"` the robot's configuration and a
camera image (`gps.PolicyInputs`): then the agents render every step, and the network
is trained on and linearised at the samples' observations.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
from flax import nnx

from visuomotor import gps, trajopt
from visuomotor.algorithms.trajectory_only import (
    TrainingState,
    TrajectoryOptimization,
    exploration_sd,
)
from visuomotor.config import ExperimentConfig
from visuomotor.envs import Task, make_agent
from visuomotor.gps.observations import policy_inputs
from visuomotor.policy import (
    MIN_IMAGE_SIZE,
    GaussianPolicy,
    TrainingSettings,
    covariance_from_precisions,
    dataset_loss,
    fit,
)
from visuomotor.pose_pretraining import load_pretrained_vision

log = logging.getLogger(__name__)


@dataclass
class GPSState(TrainingState):
    """The controller learner's state, plus the network, each condition's duals and the
    priors of the network's linearisation."""

    policy: GaussianPolicy | None = None
    #: Per condition: lambda (T, dU) and nu (T,).
    duals: list[tuple[jax.Array, jax.Array]] | None = None
    #: Per condition: the GMM prior of the linearisation (None: `[gps] policy_prior = "none"`).
    policy_priors: list[gps.PolicyPrior | None] | None = None
    #: How many policy steps the network has had (a prior fitted to an older network is
    #: refitted before use).
    policy_steps: int = 0
    #: Mirror descent, per condition: the linearised network its last trajectory step
    #: was bounded to (for the step-size rule).
    last_anchors: list | None = None
    #: Per condition: (iteration, states, observations) of the recent iterations' samples
    #: the policy step trains on (`[gps] policy_replay`), oldest first.
    replay: list[list[tuple[int, Any, Any]]] | None = None


class BADMMGPS(TrajectoryOptimization):
    """Guided policy search with BADMM duals, on one task."""

    STAGES = (*TrajectoryOptimization.STAGES, "policy", "evaluation")

    def __init__(self, config: ExperimentConfig, task: Task) -> None:
        super().__init__(config, task)
        g = config.gps
        if g.inner_iterations < 1:
            raise ValueError(f"gps.inner_iterations = {g.inner_iterations}: use 1 or more")
        if g.policy_replay < 0:
            raise ValueError(f"gps.policy_replay = {g.policy_replay}: use 0 (this "
                             "iteration's samples alone) or more")
        self.inputs = policy_inputs(config, task)
        self.training = TrainingSettings(steps=g.train_steps, batch_size=g.batch_size,
                                         learning_rate=g.learning_rate,
                                         weight_decay=g.weight_decay, seed=config.seed)
        # The held-out conditions, on which only the network is ever run.
        self.test_task = task.test_split() if task.test_conditions else None
        self.test_agent = (make_agent(self.test_task, image_size=self.image_size())
                           if self.test_task else None)
        #: This iteration's linearisations of the network: (condition, policy steps) ->
        #: (the states x it is around, the linear-Gaussian controller); see `_linearize`.
        self._linearizations: dict[tuple[int, int], tuple[jax.Array, Any]] = {}
        #: This iteration's network observations of each condition's samples (N, T, dO).
        self._observations: dict[int, jax.Array] = {}

    def image_size(self) -> tuple[int, int] | None:
        """Images for a visuomotor network (checking the image size it needs)."""
        g = self.config.gps
        if g.network != "visuomotor":
            return None
        if g.image_size < MIN_IMAGE_SIZE:
            raise ValueError(f"gps.image_size = {g.image_size}: the convolutions need at "
                             f"least {MIN_IMAGE_SIZE} pixels a side")
        return (g.image_size, g.image_size)

    def initial_state(self) -> GPSState:
        base = super().initial_state()
        g, d = self.config.gps, self.config.dynamics
        if self.inputs.visual:
            policy = GaussianPolicy.visuomotor(g.image_size, self.inputs.config_dim,
                                               self.task.dU, head=g.head,
                                               hidden=tuple(g.hidden), seed=self.config.seed)
            if g.pretrained_vision:
                load_pretrained_vision(policy, g.pretrained_vision)
        else:
            policy = GaussianPolicy.mlp(self.task.dX, self.task.dU, tuple(g.hidden),
                                        activation=g.activation, seed=self.config.seed)
        T, dU = self.task.T, self.task.dU
        duals = [(jnp.zeros((T, dU)), jnp.full(T, g.nu_initial))
                 for _ in range(self.task.num_conditions)]
        # The mixture settings are the dynamics prior's ([dynamics]).
        priors = [None if g.policy_prior == "none" else gps.PolicyPrior(
            **d.mixture_settings(), seed=self.config.seed * 1000 + 500 + c)
            for c in range(self.task.num_conditions)]
        return GPSState(iteration=base.iteration, conditions=base.conditions, key=base.key,
                        policy=policy, duals=duals, policy_priors=priors)

    def iterate(self, state: GPSState) -> dict[str, Any]:
        start, timings, timed = self._start_iteration()
        state.key, *keys = jax.random.split(state.key, self.task.num_conditions + 1)
        self._linearizations.clear()
        self._observations.clear()
        fits, samples = [], []
        record = {k: [] for k in ("distance", "kl", "eta", "trajopt_failed", "exploration_sd")}
        for c, cs in enumerate(state.conditions):
            batch, expansion, dynamics, initial = self._sample_and_fit(c, cs, keys[c], timed)
            record["exploration_sd"].append(exploration_sd(cs.controller))
            x = jnp.asarray(batch.x)  # the one array every linearisation of c is around
            observations = self.inputs.of_batch(batch, self.inputs.target(self.task, c))
            self._observations[c] = jnp.asarray(observations)
            if state.policy_priors[c] is not None:
                state.policy_priors[c].add(batch.x, observations)
            # The step size adapts once per iteration; BADMM's KL bound is to the
            # controller that drew these samples, in every inner iteration.
            epsilon = self._step_bound(state, c, expansion, dynamics, initial, x)
            cs.last = (expansion, dynamics, initial, cs.controller)
            fits.append((x, expansion, dynamics, initial, cs.controller, epsilon))
            samples.append(batch)
            record["distance"].append(self._final_distance(c, batch))

        inner_iterations = self.config.gps.inner_iterations
        for inner in range(inner_iterations):
            results = []
            for c, (x, expansion, dynamics, initial, anchor, epsilon) in enumerate(fits):
                cs = state.conditions[c]
                try:
                    result = timed("trajopt", self._trajectory_step, state, c, expansion,
                                   dynamics, initial, x, anchor, epsilon)
                except trajopt.TrajOptError as error:
                    # Keep the condition's controller for this step instead of losing
                    # the run; the failure is counted in the metrics.
                    log.warning("iteration %d, condition %d: %s; the controller is kept",
                                state.iteration, c, error)
                    result = None
                else:
                    cs.controller, cs.eta = result.controller, float(result.eta)
                results.append(result)

            t = time.perf_counter()
            losses = self._policy_step(state, self._policy_samples(state, samples))
            for c, result in enumerate(results):
                if result is not None:  # nu only in the last (as the authors' code)
                    self._update_duals(state, c, fits[c][0], result,
                                       update_nu=inner == inner_iterations - 1)
            timings["policy"] += time.perf_counter() - t
        record["kl"] = [float("nan") if r is None else float(r.kl) for r in results]
        record["eta"] = [cs.eta for cs in state.conditions]
        record["step_mult"] = [cs.step_mult for cs in state.conditions]
        record["trajopt_failed"] = [r is None for r in results]
        record |= self._diagnostics(state, fits, results)

        t = time.perf_counter()
        evaluation = gps.network_evaluation(state.policy, self.inputs, self.task, self.agent,
                                            self.test_task, self.test_agent)
        timings["evaluation"] = time.perf_counter() - t

        return self._finish_iteration(state, start, timings, record | evaluation | {
            "policy_loss": list(losses)})

    def _diagnostics(self, state: GPSState, fits, results) -> dict[str, Any]:
        """What the authors' users watch, per iteration: each condition's KL(p || pi) of
        the new controller to the trained network (linearised around the condition's
        samples, under the controller's marginals; NaN after a failed step), the mean and
        median nu_t (BADMM, dual gradient descent), and the trace of the network's covariance."""
        kls = [float("nan") if result is None else self._kl_to_policy(state, c, fits[c][0], result)
               for c, result in enumerate(results)]
        out = {"kl_to_policy": kls,
               "policy_cov_trace": float(jnp.trace(state.policy.cov.get_value()))}
        duals = self._policy_step_duals(state)
        if duals is not None:  # (mirror descent has none)
            out["nu_mean"] = [float(jnp.mean(nu)) for _, nu in duals]
            out["nu_median"] = [float(jnp.median(nu)) for _, nu in duals]
        return out

    def _step_bound(self, state: GPSState, c: int, expansion, dynamics, initial, x) -> float:
        """The trajectory step's KL bound epsilon (the controllers' step-size rule)."""
        return self._epsilon(state.conditions[c], expansion, dynamics, initial)

    def _kl_to_policy(self, state: GPSState, c: int, x, result) -> float:
        """KL(p || pi) of condition c's new controller to the trained network linearised
        around its samples x (cached: BADMM's dual step has just linearised it)."""
        return float(jnp.sum(trajopt.controller_kl_per_step(
            state.conditions[c].controller, self._linearize(state, c, x), result.mu,
            result.sigma)))

    def _trajectory_step(self, state: GPSState, c: int, expansion, dynamics, initial, x,
                         anchor, epsilon: float):
        """BADMM's: LQR on c + lambda^T u - nu log pi under KL(p || anchor) <= epsilon,
        anchor the controller that drew this iteration's samples."""
        cs = state.conditions[c]
        lam, nu = state.duals[c]
        cost = gps.trajectory_cost(trajopt.quadratic_cost(expansion), lam, nu,
                                   self._linearize(state, c, x))
        return trajopt.optimize_augmented(cost, dynamics, initial, anchor, epsilon,
                                          cs.eta, nu)

    def _update_duals(self, state: GPSState, c: int, x, result, update_nu: bool = True,
                      ) -> None:
        """BADMM's dual step and (if `update_nu`) the nu schedule, from the new
        controller's marginals and the network (just trained) linearised around the
        condition's samples."""
        cs, (lam, nu) = state.conditions[c], state.duals[c]
        linear_policy = self._linearize(state, c, x)
        d_x = self.task.dX
        controller_mean = result.mu[:, d_x:]
        policy_mean = (jnp.einsum("tux,tx->tu", linear_policy.K, result.mu[:, :d_x])
                       + linear_policy.k)
        kl = trajopt.controller_kl_per_step(cs.controller, linear_policy, result.mu,
                                            result.sigma)
        state.duals[c] = (gps.dual_step(lam, nu, controller_mean, policy_mean,
                                        self.config.gps.alpha),
                          gps.update_nu(nu, kl) if update_nu else nu)

    def _linearize(self, state: GPSState, c: int, x: jax.Array):
        """The network as a linear-Gaussian controller around condition c's samples x,
        each step's fit pulled toward the condition's GMM prior (refitted first if the
        network changed since). Within an iteration the same (x, network) is asked for
        more than once (mirror descent's step size and its step; BADMM's dual step and
        the next inner iteration's trajectory step): computed once."""
        key = (c, state.policy_steps)
        cached = self._linearizations.get(key)
        if cached is not None and cached[0] is x:
            return cached[1]
        linear_policy = self._fit_linearization(state, c, x)
        self._linearizations[key] = (x, linear_policy)
        return linear_policy

    def _fit_linearization(self, state: GPSState, c: int, x: jax.Array):
        policy, prior = state.policy, state.policy_priors[c]
        graphdef, params = nnx.split(policy)
        compiled = gps.compiled_mean(graphdef)  # (eager calls of a CNN cost seconds each)

        def policy_mean(observations, batch=500):
            # 500 at a time: a CNN on thousands of images at once needs gigabytes.
            flat = observations.reshape(-1, observations.shape[-1])
            out = jnp.concatenate([compiled(params, flat[i:i + batch])
                                   for i in range(0, len(flat), batch)])
            return out.reshape(*observations.shape[:-1], -1).astype(jnp.float64)

        mean = policy_mean(self._observations[c])
        niw = None
        if prior is not None:
            if prior.fitted_to != state.policy_steps:
                prior.fit(policy_mean, tag=state.policy_steps)
            niw = prior.step_priors(x, mean)
        return gps.linearize_policy(x, mean, policy.cov.get_value(), prior=niw)

    def _policy_samples(self, state: GPSState, samples) -> list[tuple[Any, Any]]:
        """Per condition, the (states, observations) the policy step trains on: this
        iteration's samples, and with `[gps] policy_replay = R` those of the R iterations
        before (JMLR Section 4.3: the network sees more of the state space; their targets
        are the current controllers' actions at those states). Called once per inner
        iteration; the replay advances with the iteration."""
        keep = self.config.gps.policy_replay
        current = [(jnp.asarray(b.x), self._observations[c]) for c, b in enumerate(samples)]
        if keep == 0:
            return current
        if state.replay is None:
            state.replay = [[] for _ in samples]
        out = []
        for c, (x, obs) in enumerate(current):
            recent = state.replay[c]
            if not recent or recent[-1][0] != state.iteration:  # first inner iteration
                recent.append((state.iteration, x, obs))
                del recent[:-(keep + 1)]
            out.append((jnp.concatenate([r[1] for r in recent]),
                        jnp.concatenate([r[2] for r in recent])))
        return out

    def _policy_step(self, state: GPSState, samples) -> tuple[float, float]:
        """Fit the network to the minimiser of the policy step's Lagrangian: every
        controller's mean at its samples' states shifted by S_t lambda_t / nu_t, weighted
        by nu_t times the controller's precision (`gps.controller_pairs`), the network
        seeing its observations of those states; set its covariance in closed form.
        `samples`: per condition (states (N, T, dX), observations (N, T, dO)).
        Returns the weighted loss on all pairs before and after."""
        policy = state.policy
        pairs = gps.controller_pairs([cs.controller for cs in state.conditions],
                                     [x for x, _ in samples], [o for _, o in samples],
                                     duals=self._policy_step_duals(state))
        before = dataset_loss(policy, *pairs) if bool(policy.normalized.get_value()) \
            else float("nan")  # (a first fit sets the normalisation: no "before" yet)
        frozen = state.iteration < self.config.gps.frozen_vision_iterations
        fit(policy, *pairs, self.training, trainable=FULLY_CONNECTED if frozen else nnx.Param)
        policy.cov.set_value(covariance_from_precisions(pairs[2]))
        state.policy_steps += 1
        return before, dataset_loss(policy, *pairs)

    def _policy_step_duals(self, state: GPSState):
        """The (lambda, nu) of each condition the policy step's Lagrangian holds."""
        return state.duals



#: The policy step's trainable parameters while the vision layers are frozen.
FULLY_CONNECTED = nnx.All(nnx.Param, nnx.PathContains("mlp"))


class MDGPS(BADMMGPS):
    """Mirror-descent guided policy search (Montgomery & Levine 2016, the variant the
    same group and most users prefer): no duals; the trajectory step bounds the KL to
    the network linearised around the condition's samples instead of to the previous
    controller, min E_p[c] s.t. KL(p || pi) <= epsilon, and the policy step is the same.
    The first iteration, before the network has been trained, bounds the KL to the
    previous controller. The step size follows the network's improvement, not the
    controller's (`_step_bound`)."""

    def _step_bound(self, state: GPSState, c: int, expansion, dynamics, initial, x) -> float:
        """Mirror descent's step-size rule (as the authors' code): did the network
        improve as much as the last trajectory step predicted? previous = the network's
        last linearisation and predicted = the controller fitted to be near it, both
        under the last fit; actual = the network's new linearisation under this fit.
        Until the network has been linearised once, the controllers' rule."""
        cs, anchors = state.conditions[c], state.last_anchors
        if cs.last is None or anchors is None or anchors[c] is None:
            return self._epsilon(cs, expansion, dynamics, initial)
        last_cost, last_dynamics, last_initial, _ = cs.last
        return self._adapted_epsilon(cs, trajopt.improvement(
            anchors[c], cs.controller, last_cost, last_dynamics, last_initial, expansion,
            dynamics, initial, actual_controller=self._linearize(state, c, x)))

    def _trajectory_step(self, state: GPSState, c: int, expansion, dynamics, initial, x,
                         anchor, epsilon: float):
        cs = state.conditions[c]
        if state.policy_steps > 0:  # else: the sampling controller
            anchor = self._linearize(state, c, x)
            if state.last_anchors is None:
                state.last_anchors = [None] * self.task.num_conditions
            state.last_anchors[c] = anchor
        return trajopt.optimize(expansion, dynamics, initial, anchor, epsilon, cs.eta)

    def _update_duals(self, state: GPSState, c: int, x, result, update_nu: bool = True,
                      ) -> None:
        pass  # mirror descent has no duals

    def _kl_to_policy(self, state: GPSState, c: int, x, result) -> float:
        """The KL its trajectory step bounded: to the network linearised before this
        policy step (linearising the new one would cost a GMM fit per condition, 8 % of
        an iteration on arm7_peg); NaN in the first iteration, bounded to the previous
        controller."""
        return float(result.kl) if state.policy_steps > 1 else float("nan")

    def _policy_step_duals(self, state: GPSState):
        return None  # its policy step is a plain precision-weighted regression


class DualGradientGPS(BADMMGPS):
    """Guided policy search with the simpler dual gradient descent formulation the paper
    used for its simulated network results (Section 6.1; Levine & Abbeel 2014): the
    constraint is KL(p || pi) at every step, with one multiplier nu_t per step and no
    multiplier on the actions' means (lambda stays 0). The trajectory step is BADMM's
    with lambda = 0 (min E_p[c] + nu_t KL_t(p || pi) under the bound on KL(p || p_prev));
    the policy step minimises sum nu_t KL(pi || p_t) (`gps.controller_pairs` with the
    duals: weights nu_t P_t); the dual step is gradient ascent on the multipliers,
    nu_t <- max(0, nu_t + `[gps] dgd_step` KL_t(p || pi)) (the authors' code's
    "standard DGD step", its default step 10)."""

    def _update_duals(self, state: GPSState, c: int, x, result, update_nu: bool = True,
                      ) -> None:
        if not update_nu:
            return  # its only duals are the nu_t
        cs, (lam, nu) = state.conditions[c], state.duals[c]
        kl = trajopt.controller_kl_per_step(cs.controller, self._linearize(state, c, x),
                                            result.mu, result.sigma)
        state.duals[c] = (lam, jnp.maximum(nu + self.config.gps.dgd_step * kl, 0.0))
