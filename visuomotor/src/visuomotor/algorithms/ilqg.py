"""iLQG with the true model: the reference line of the paper's simulated comparisons.

Unlike guided policy search, which fits linear dynamics to samples, this linearises the
*true* simulator around its current nominal trajectory and runs deterministic rollouts
on it (Levine et al., JMLR 2016, Section 6: "iLQG with the true model"). The optimiser
is `trajopt.ilqg.optimize` (pure, over callables); here are the task's rollout (the
actions stored clipped, what the arm actually receives, so the cost and the
linearisation are taken at the applied torques), MuJoCo's finite-difference
linearisation (`envs.linearization.true_dynamics`) and the task cost's expansion.
"""

from __future__ import annotations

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
from visuomotor.trajopt.ilqg import ILQGResult, Trajectory, optimize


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
    torque that holds x0: the same start as the learners' with hold_torque."""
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


__all__ = ["ILQGResult", "default_initial_controller", "ilqg", "task_rollout"]
