"""iLQG with the true model: linearisation, descent on peg2d, the linear-quadratic case."""

import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor.algorithms.ilqg import ilqg, task_rollout
from visuomotor.costs import CostExpansion, task_cost
from visuomotor.dynamics import LinearDynamics
from visuomotor.envs import make, make_agent
from visuomotor.envs.linearization import true_dynamics
from visuomotor.reproduce.ilqg_line import ilqg_reference
from visuomotor.trajopt.ilqg import Trajectory, optimize


def _random_trajectory(task, agent, steps, seed=0, scale=3.0):
    rng = np.random.default_rng(seed)
    obs = agent.reset(0)
    xs, us = [], []
    for _ in range(steps):
        u = scale * rng.normal(size=task.dU)
        xs.append(obs.x)
        us.append(u)
        obs = agent.step(u)
    return np.stack(xs), np.stack(us), obs.x


def _fd_step_jacobian(task, agent, x, u, h=1e-6):
    """Centred differences of agent.step from a set state, in [qpos, qvel, u] columns."""
    nq, dX, dU = task.nq, task.dX, task.dU
    z = np.concatenate([x, u])
    J = np.zeros((dX, dX + dU))
    for i in [*range(2 * nq), *range(dX, dX + dU)]:
        out = []
        for s in (h, -h):
            zz = z.copy()
            zz[i] += s
            agent.set_state(zz[:nq], zz[nq : 2 * nq])
            out.append(agent.step(zz[dX:]).x)
        J[:, i] = (out[0] - out[1]) / (2 * h)
    return J


@pytest.mark.parametrize("name", ["peg2d", "arm7_peg"])
def test_linearisation_matches_finite_differences_of_step(name):
    task = make(name, short=10)
    agent = make_agent(task)
    x, u, x_last = _random_trajectory(task, agent, 4)
    dyn = true_dynamics(task, 0, x, u, agent=agent)
    F, f = np.asarray(dyn.F), np.asarray(dyn.f)
    assert F.shape == (4, task.dX, task.dX + task.dU)
    assert f.shape == (4, task.dX) and np.asarray(dyn.cov).shape == (4, task.dX, task.dX)
    nxt = np.concatenate([x[1:], x_last[None]])
    for t in range(4):
        z = np.concatenate([x[t], u[t]])
        np.testing.assert_allclose(F[t] @ z + f[t], nxt[t], atol=1e-8)
        J = _fd_step_jacobian(task, agent, x[t], u[t])
        np.testing.assert_allclose(F[t], J, atol=1e-6)
    if task.ee_in_state:  # ee block of x is derived, not an input of the step map
        assert np.all(F[:, :, 2 * task.nq : task.dX] == 0)


def test_saturated_control_has_zero_column():
    task = make("peg2d", short=5)
    agent = make_agent(task)
    x0 = agent.reset(0).x
    u = np.array([1e3, 0.0])  # far beyond the shoulder's range
    F = np.asarray(true_dynamics(task, 0, x0[None], u[None], agent=agent).F)[0]
    assert np.all(F[:, task.dX] == 0)
    assert np.abs(F[:, task.dX + 1]).max() > 0


def test_ilqg_peg2d_decreases_cost_and_distance():
    task = make("peg2d", short=60)
    r = ilqg(task, 0, iterations=6)
    costs = np.asarray(r.costs)
    assert len(costs) >= 3
    assert np.all(np.diff(costs) < 0)  # every accepted iteration lowers the true cost
    assert r.final_distance < r.distances[0]  # the initial (holding) controller's
    # the returned controller reproduces the final nominal rollout
    agent = make_agent(task)
    again = task_rollout(agent, task_cost(task, 0), 0, np.asarray(r.controller.K),
                         np.asarray(r.controller.k))
    assert again.cost == pytest.approx(r.costs[-1], rel=1e-9)
    assert float(jnp.max(r.controller.cov)) <= 1e-5
    assert r.rollouts >= r.iterations + 1 and r.linearisations >= r.iterations


def _linear_quadratic(curvature: float = 1.0):
    """(rollout, linearise, expand, K0, k0) of a linear system with a quadratic cost. The
    cost's expansion is exact at 1; else it has the cost's gradient at the trajectory
    and `curvature` times its Hessian (at 1/20 the model's step is ~20x too long)."""
    rng = np.random.default_rng(1)
    T, dX, dU = 15, 3, 2
    A = np.eye(dX) + 0.1 * rng.normal(size=(dX, dX))
    B = rng.normal(size=(dX, dU))
    x0 = rng.normal(size=dX)
    Q, R = np.diag([1.0, 2.0, 0.5]), 0.1 * np.eye(dU)
    target = np.array([1.0, -1.0, 0.5])

    def rollout(K, k):
        x, X, U = x0, [], []
        for t in range(T):
            u = K[t] @ x + k[t]
            X.append(x)
            U.append(u)
            x = A @ x + B @ u
        X, U = np.stack(X), np.stack(U)
        d = X - target
        cost = 0.5 * np.einsum("ti,ij,tj->", d, Q, d) + 0.5 * np.einsum("ti,ij,tj->", U, R, U)
        return Trajectory(x=X, u=U, cost=float(cost))

    F = jnp.asarray(np.broadcast_to(np.concatenate([A, B], 1), (T, dX, dX + dU)))
    dyn = LinearDynamics(F=F, f=jnp.zeros((T, dX)), cov=jnp.zeros((T, dX, dX)))

    def expand(traj):  # absolute coordinates; exact when curvature = 1
        Qm, Rm = curvature * Q, curvature * R
        lx = (traj.x - target) @ Q - traj.x @ Qm  # the true gradient at the trajectory
        lu = traj.u @ R - traj.u @ Rm
        return CostExpansion(
            l=jnp.full((T,), 0.5 * target @ Q @ target), lx=jnp.asarray(lx),
            lu=jnp.asarray(lu), lxx=jnp.tile(Qm, (T, 1, 1)), luu=jnp.tile(Rm, (T, 1, 1)),
            lux=jnp.zeros((T, dU, dX)))

    return rollout, lambda _: dyn, expand, np.zeros((T, dU, dX)), np.zeros((T, dU))


def test_linear_quadratic_converges_in_one_iteration():
    r = optimize(*_linear_quadratic(), iterations=5, mu_init=0.0, tol=1e-10)
    assert r.history[0]["alpha"] == 1.0
    assert r.converged
    # one Newton step reaches the optimum: later iterations improve by round-off only
    assert r.costs[1] < r.costs[0]
    assert r.costs[-1] == pytest.approx(r.costs[1], rel=1e-10)


def test_the_line_search_starts_near_the_last_accepted_step():
    """With a cost model 100x too flat only steps near 1/100 pass; started at 4x the last
    accepted step, the search skips the failing long ones and takes the same steps."""
    problem = _linear_quadratic(curvature=1 / 100)
    cold = optimize(*problem, iterations=8, mu_init=0.0, tol=0.0, warm_line_search=False)
    warm = optimize(*problem, iterations=8, mu_init=0.0, tol=0.0)
    assert all(h["alpha"] <= 2**-6 for h in cold.history)  # 7 failing tries each time
    assert [h["alpha"] for h in warm.history] == [h["alpha"] for h in cold.history]
    assert warm.costs == pytest.approx(cold.costs, rel=1e-12)
    assert warm.costs[-1] < 0.6 * warm.costs[0]
    assert warm.rollouts < 0.6 * cold.rollouts


def test_ilqg_reference_dict():
    out = ilqg_reference("peg2d", iterations=1, conditions=[1], short=60)  # jit cache reuse
    assert out["conditions"] == [1] and out["horizon"] == 60
    assert len(out["final_distance"]) == 1 and out["rollouts_total"] >= 2
    assert out["cost"][0] < out["initial_cost"][0]
    assert np.isfinite(out["final_distance"][0]) and np.isfinite(out["mean_final_distance"])
