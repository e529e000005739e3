"""iLQG as a pure optimiser over callables: give it a deterministic rollout, a
linearisation of the dynamics around a trajectory and the cost's expansion around it.
`visuomotor.algorithms.ilqg` poses the paper's tasks on it with MuJoCo's own model.

Each iteration: linearise around the nominal (deterministic) rollout, expand the cost
around it (absolute coordinates), and run the LQR backward pass (`lqr_backward`) on that
cost plus a Levenberg-Marquardt proximal term mu/2 |u - u_bar|^2 (mu is added to Q_uu at
every step and the pass stays a plain LQR on a modified cost). The line search scales
the feedforward deviation, u = u_bar + alpha (k_dev) + K (x - x_bar), alpha in
{1, 1/2, 1/4, ...}, and keeps the first rollout whose true total cost is lower. A failed
pass (Q_uu not positive definite) or a failed line search multiplies mu by `mu_factor`
and retries; a success divides it. Iterations stop when the relative improvement is
below `tol`, or mu exceeds `mu_max`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import LinearDynamics
from visuomotor.trajopt.lqr import QuadraticCost, lqr_backward, quadratic_cost

if TYPE_CHECKING:  # the expansion is duck-typed: costs sit beside trajopt, not below it
    from visuomotor.costs import CostExpansion

CONTROLLER_VARIANCE = 1e-6  # covariance of the returned controller (near-deterministic)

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
def _regularised_cost(expansion: CostExpansion, u_bar, mu) -> QuadraticCost:
    """Absolute quadratic cost plus mu/2 |u - u_bar|^2."""
    q = quadratic_cost(expansion)
    dU = u_bar.shape[-1]
    dX = q.C.shape[-1] - dU
    C = q.C.at[:, dX:, dX:].add(mu * jnp.eye(dU, dtype=q.C.dtype))
    c = q.c.at[:, dX:].add(-mu * u_bar)
    const = q.const + 0.5 * mu * jnp.sum(u_bar * u_bar, axis=-1)
    return QuadraticCost(C=C, c=c, const=const)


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
    around traj in *absolute* coordinates (the fields of `costs.CostExpansion`).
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
            res = lqr_backward(_regularised_cost(expansion, u_bar, mu), dyn)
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
