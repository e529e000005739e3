"""The walker task: the paper's sizes and horizon, its cost, a body that needs balance
control, and the travel goal with falls."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor import envs
from visuomotor.costs import CostInputs, task_cost
from visuomotor.envs import Observation, rollout


@pytest.fixture(scope="module")
def task():
    return envs.make("walker")


def test_sizes_and_cost(task):
    assert (task.dX, task.dU, task.T, task.dt) == (18, 6, 500, 0.01)  # 5 s at 100 Hz
    agent = envs.make_agent(task)
    x0 = agent.reset(0).x
    assert x0[1] == pytest.approx(1.2)  # qpos[1] is the root height itself
    assert len(task.test_conditions) == 4
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(3, 18)), rng.normal(size=(3, 6)) * 50
    inputs = CostInputs(jnp.asarray(x), jnp.asarray(u), jnp.zeros((3, 3)), jnp.zeros((3, 3, 18)))
    # The paper's: 1/2 wu |u|^2 + 1/2 wv (v_x - 2.1)^2 + 1/2 wh (p_y - 1.1)^2, wu 1e-4,
    # wv 1, wh 1 (Appendix B.1).
    expected = (0.5e-4 * np.sum(u * u, axis=1) + 0.5 * (x[:, 9] - 2.1) ** 2
                + 0.5 * (x[:, 1] - 1.1) ** 2)
    np.testing.assert_allclose(np.asarray(task_cost(task, 0).value(inputs)), expected,
                               rtol=1e-12)
    # The demonstration's cost holds the root height and the torso up as well.
    demo = task.replace(cost=task.demonstration_cost)
    expected_demo = (0.5e-4 * np.sum(u * u, axis=1) + 0.5 * (x[:, 9] - 2.1) ** 2
                     + 50.0 * (x[:, 1] - 1.1) ** 2 + 5.0 * x[:, 2] ** 2)
    np.testing.assert_allclose(np.asarray(task_cost(demo, 0).value(inputs)), expected_demo,
                               rtol=1e-12)


def test_without_balance_control_it_falls(task):
    """Joint torques alone do not hold the torso up: it is an inverted pendulum on
    narrow feet (the reason the paper starts the walker from a stabilised demonstration)."""
    out = rollout(envs.make_agent(task), lambda t, obs: -100.0 * obs.x[3:9] - 10.0 * obs.x[12:18],
                  0)
    last = Observation(x=out.X[-1], ee=out.EE[-1], ee_jac=out.EE_JAC[-1], condition=0)
    assert out.X[0, 1] == pytest.approx(1.2) and task.fallen(last)
    assert task.distance(last) == task.goal_distance  # a fall keeps none of the way


def test_distance_counts_the_way_of_a_walker_still_up(task):
    def at(x0, z):
        x = np.zeros(18)
        x[0], x[1] = x0, z
        return Observation(x=x, ee=np.zeros(3), ee_jac=np.zeros((3, 18)), condition=0)

    assert task.distance(at(1.5, 1.1)) == pytest.approx(task.goal_distance - 1.5)
    assert task.distance(at(6.0, 1.0)) == 0.0 and task.success(at(6.0, 1.0))
    assert not task.success(at(6.0, 0.5))
