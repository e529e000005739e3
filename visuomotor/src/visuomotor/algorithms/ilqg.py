"""iLQG with the true model: the reference line of the paper's simulated comparisons.

Unlike guided policy search, which fits linear dynamics to samples, this optimiser
linearises the *true* simulator around its current nominal trajectory and runs
deterministic rollouts on it (Levine et al., JMLR 2016, Section 6: "iLQG with the true
model").

Linearisation: `envs.linearization.true_dynamics` (MuJoCo's finite differences).

Optimiser (`optimize`, `ilqg`)
------------------------------
Each iteration: linearise around the nominal (deterministic) rollout, expand the task
cost around it (`task_cost`, re-centred with `trajopt.absolute_expansion`), and run the
LQR backward pass (`trajopt.lqr_backward`) on that cost plus a Levenberg-Marquardt
proximal term mu/2 |u - u_bar|^2 (mu is added to Q_uu at every step and the pass stays
a plain LQR on a modified cost). The line search scales the feedforward deviation,
u = u_bar + alpha (k_dev) + K (x - x_bar), alpha in {1, 1/2, 1/4, ...}, and keeps the
first rollout whose true total cost is lower. A failed pass (Q_uu not positive definite)
or a failed line search multiplies mu by `mu_factor` and retries; a success divides it.
Iterations stop when the relative improvement is below `tol`, or mu exceeds `mu_max`.

The nominal actions are stored clipped (what the arm actually receives), so the cost and
the linearisation are taken at the applied torques.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor import trajopt
from visuomotor.controllers import (
    InitialControllerSettings,
    LinearGaussianController,
    initial_controller,
)
from visuomotor.costs import CostExpansion, CostInputs, SumCost, task_cost
from visuomotor.dynamics import LinearDynamics
from visuomotor.envs import Observation, Task, make_agent
from visuomotor.envs.linearization import true_dynamics

CONTROLLER_VARIANCE = 1e-6  # covariance of the returned controller (near-deterministic)


# ----------------------------------------------------------------------------- generic core


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A deterministic rollout: x (T, dX), u (T, dU) (applied, i.e. clipped, actions),
    its total cost, and whatever the problem needs besides (`extra`)."""

    x: np.ndarray
    u: np.ndarray
    cost: float
    extra: Any = None


@dataclass
class ILQGResult:
    """Outcome of `ilqg` / `optimize`.

    controller: the final controller (K, k from the last accepted pass; covariance
        `controller_variance` * I), reproducing `trajectory` when rolled out.
    costs: true total cost of the nominal rollout, initial one first, then one entry per
        accepted iteration (non-increasing).
    final_distance / distances: task.distance of the last observation of the final /
        of every nominal rollout (NaN for task-free problems).
    rollouts: deterministic rollouts run (nominal + line-search tries);
    linearisations: linearisations of the whole trajectory.
    """

    controller: LinearGaussianController
    trajectory: Trajectory
    costs: list[float]
    final_distance: float = float("nan")
    distances: list[float] = field(default_factory=list)
    iterations: int = 0
    rollouts: int = 0
    linearisations: int = 0
    converged: bool = False
    mu: float = 0.0
    seconds: float = 0.0
    history: list[dict[str, Any]] = field(default_factory=list)


@jax.jit
def _regularised_cost(expansion: CostExpansion, u_bar, mu) -> trajopt.QuadraticCost:
    """Absolute quadratic cost plus mu/2 |u - u_bar|^2."""
    q = trajopt.quadratic_cost(expansion)
    dU = u_bar.shape[-1]
    dX = q.C.shape[-1] - dU
    C = q.C.at[:, dX:, dX:].add(mu * jnp.eye(dU, dtype=q.C.dtype))
    c = q.c.at[:, dX:].add(-mu * u_bar)
    const = q.const + 0.5 * mu * jnp.sum(u_bar * u_bar, axis=-1)
    return trajopt.QuadraticCost(C=C, c=c, const=const)


def _feedforward_scaled(
    K: np.ndarray, k: np.ndarray, x_bar: np.ndarray, u_bar: np.ndarray, alpha: float
):
    """Controller u = u_bar + alpha (K x_bar + k - u_bar) + K (x - x_bar), as (K, k_alpha)."""
    k_dev = np.einsum("tux,tx->tu", K, x_bar) + k - u_bar
    return u_bar - np.einsum("tux,tx->tu", K, x_bar) + alpha * k_dev


def _small_cov_controller(K, k, variance: float) -> LinearGaussianController:
    T, dU, _ = np.shape(K)
    cov = jnp.broadcast_to(variance * jnp.eye(dU), (T, dU, dU))
    return LinearGaussianController.from_covariance(jnp.asarray(K), jnp.asarray(k), cov)


def optimize(
    rollout: Callable[[np.ndarray, np.ndarray], Trajectory],
    linearise: Callable[[Trajectory], LinearDynamics],
    expand: Callable[[Trajectory], CostExpansion],
    K0: np.ndarray,
    k0: np.ndarray,
    *,
    iterations: int = 50,
    tol: float = 1e-4,
    mu_init: float = 1e-6,
    mu_min: float = 1e-8,
    mu_max: float = 1e10,
    mu_factor: float = 10.0,
    min_alpha: float = 2.0**-10,
    controller_variance: float = CONTROLLER_VARIANCE,
    distance: Callable[[Trajectory], float] | None = None,
    warm_line_search: bool = True,
    verbose: bool = False,
) -> ILQGResult:
    """iLQG on an abstract deterministic problem (see the module docstring).

    rollout(K (T, dU, dX), k (T, dU)) -> Trajectory of u = K x + k (deterministic);
    linearise(traj) -> LinearDynamics around traj; expand(traj) -> the cost's expansion
    around traj in *absolute* coordinates (fields of `CostExpansion`).
    mu below mu_min is set to 0 (pure Gauss-Newton step). warm_line_search: the line
    search starts at 4x the last accepted step (else at 1 every iteration).
    """
    start = time.perf_counter()
    K0 = np.asarray(K0, dtype=np.float64)
    k0 = np.asarray(k0, dtype=np.float64)
    dist = distance or (lambda _: float("nan"))
    traj = rollout(K0, k0)
    K_cur, k_cur = K0, k0
    result = ILQGResult(
        controller=_small_cov_controller(K0, k0, controller_variance),
        trajectory=traj,
        costs=[traj.cost],
        distances=[dist(traj)],
        rollouts=1,
        mu=mu_init,
    )
    mu = mu_init if mu_init >= mu_min else 0.0
    # The line search starts at 4x the last accepted step rather than at 1: on the
    # swimmer every step is accepted near min_alpha, and starting from 1 spent ~20
    # rollouts per iteration (most of a demonstration's time) on steps that fail.
    alpha_start = 1.0
    for it in range(iterations):
        t0 = time.perf_counter()
        dyn = linearise(traj)
        result.linearisations += 1
        expansion = expand(traj)
        t1 = time.perf_counter()
        u_bar = jnp.asarray(traj.u)
        accepted = None
        tries = 0
        while accepted is None and mu <= mu_max:
            res = trajopt.lqr_backward(_regularised_cost(expansion, u_bar, mu), dyn)
            if bool(res.ok):
                K = np.asarray(res.controller.K)
                k = np.asarray(res.controller.k)
                alpha = alpha_start
                while alpha >= min_alpha:
                    k_a = _feedforward_scaled(K, k, traj.x, traj.u, alpha)
                    cand = rollout(K, k_a)
                    result.rollouts += 1
                    tries += 1
                    if np.isfinite(cand.cost) and cand.cost < traj.cost:
                        accepted = (cand, K, k_a, alpha)
                        break
                    alpha *= 0.5
            if accepted is None:
                mu = max(mu * mu_factor, mu_min)
        t2 = time.perf_counter()
        if accepted is None:
            result.converged = True  # no descent at any regularisation: a local minimum
            if verbose:
                print(f"iter {it}: no improvement up to mu {mu_max:g}; stopping")
            break
        cand, K_cur, k_cur, alpha = accepted
        if warm_line_search:
            alpha_start = min(1.0, 4.0 * alpha)
        rel = (traj.cost - cand.cost) / max(abs(traj.cost), 1e-300)
        traj = cand
        result.costs.append(traj.cost)
        result.distances.append(dist(traj))
        result.iterations = it + 1
        result.history.append({
            "iteration": it, "cost": traj.cost, "distance": result.distances[-1],
            "alpha": alpha, "mu": mu, "line_search_rollouts": tries,
            "seconds": {"linearise": t1 - t0, "solve": t2 - t1},
        })
        if verbose:
            print(f"iter {it}: cost {traj.cost:.6g} dist {result.distances[-1]:.4f} "
                  f"alpha {alpha:g} mu {mu:.3g} ({t1 - t0:.2f}+{t2 - t1:.2f} s)")
        mu = mu / mu_factor
        if mu < mu_min:
            mu = 0.0
        if rel < tol:
            result.converged = True
            break
    result.controller = _small_cov_controller(K_cur, k_cur, controller_variance)
    result.trajectory = traj
    result.final_distance = result.distances[-1]
    result.mu = mu
    result.seconds = time.perf_counter() - start
    return result


# ----------------------------------------------------------------------------- the task


@jax.jit
def _absolute_task_expansion(cost: SumCost, x, u, ee, ee_jac) -> CostExpansion:
    return trajopt.absolute_expansion(cost.expand(CostInputs(x, u, ee, ee_jac)), x, u)


@jax.jit
def _total_cost(cost: SumCost, x, u, ee, ee_jac) -> jax.Array:
    return jnp.sum(cost.value(CostInputs(x, u, ee, ee_jac)))


def default_initial_controller(
    task: Task, condition: int, agent=None, settings: InitialControllerSettings | None = None
) -> LinearGaussianController:
    """GPS's initial controller (LQR holding x0 on a guessed double integrator) plus the
    torque that holds x0: the same start as `TrajectoryOptimization` with hold_torque."""
    agent = make_agent(task) if agent is None else agent
    x0 = np.asarray(agent.reset(condition).x)
    return initial_controller(x0, task.dU, task.T, task.dt, settings,
                              state_order=agent.actuated_state_order(),
                              feedforward=agent.holding_torque(condition))


def task_rollout(agent, cost: SumCost, condition: int, K, k) -> Trajectory:
    """Deterministic rollout of u = K x + k on the simulator; actions stored clipped.
    `extra` holds (ee (T, dE), ee_jac (T, dE, dX), last observation)."""
    task = agent.task
    T = task.T
    obs = agent.reset(condition)
    X, U, EE, J = [], [], [], []
    for t in range(T):
        u = np.clip(K[t] @ obs.x + k[t], agent.u_min, agent.u_max)
        if not np.all(np.isfinite(u)):
            return Trajectory(x=np.zeros((T, task.dX)), u=np.zeros((T, task.dU)),
                              cost=float("inf"))
        X.append(obs.x)
        U.append(u)
        EE.append(obs.ee)
        J.append(obs.ee_jac)
        if t < T - 1:
            obs = agent.step(u)
    X, U, EE, J = map(np.stack, (X, U, EE, J))
    total = float(_total_cost(cost, jnp.asarray(X), jnp.asarray(U), jnp.asarray(EE),
                              jnp.asarray(J)))
    return Trajectory(x=X, u=U, cost=total, extra=(EE, J, obs))


def ilqg(
    task: Task,
    condition: int,
    iterations: int = 50,
    initial_controller: LinearGaussianController | None = None,
    *,
    agent=None,
    eps: float = 1e-6,
    verbose: bool = False,
    **settings,
) -> ILQGResult:
    """iLQG with the true (MuJoCo) model on one condition of `task`.

    initial_controller: its mean (K, k) gives the first nominal rollout; default
    `default_initial_controller` (what GPS starts from). settings: `optimize`'s keywords
    (tol, mu_init, mu_min, mu_max, mu_factor, min_alpha, controller_variance,
    warm_line_search).
    """
    agent = make_agent(task) if agent is None else agent
    cost = task_cost(task, condition)
    if initial_controller is None:
        initial_controller = default_initial_controller(task, condition, agent)

    def rollout(K, k):
        return task_rollout(agent, cost, condition, K, k)

    def linearise(traj: Trajectory) -> LinearDynamics:
        return true_dynamics(task, condition, traj.x, traj.u, agent=agent, eps=eps)

    def expand(traj: Trajectory) -> CostExpansion:
        ee, J, _ = traj.extra
        return _absolute_task_expansion(cost, jnp.asarray(traj.x), jnp.asarray(traj.u),
                                        jnp.asarray(ee), jnp.asarray(J))

    def distance(traj: Trajectory) -> float:
        if traj.extra is None:
            return float("inf")
        obs: Observation = traj.extra[2]
        return task.distance(obs, condition)

    return optimize(rollout, linearise, expand, np.asarray(initial_controller.K),
                    np.asarray(initial_controller.k), iterations=iterations,
                    distance=distance, verbose=verbose, **settings)


__all__ = [
    "ILQGResult",
    "Trajectory",
    "default_initial_controller",
    "ilqg",
    "optimize",
    "task_rollout",
]
