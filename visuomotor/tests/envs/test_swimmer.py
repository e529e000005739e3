"""The swimmer task: sizes and cost of the paper, a fluid that turns strokes into
thrust, and the travel goal's distance."""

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
    return envs.make("swimmer")


def test_sizes_and_cost_are_the_papers(task, numpy_step_cost):
    assert (task.dX, task.dU, task.T, task.dt) == (10, 2, 400, 0.05)  # 20 s at 20 Hz
    assert task.T * task.dt == pytest.approx(20.0)
    assert task.cost.wu == 2e-5 and task.goal == "travel" and task.goal_distance == 2.0
    assert task.num_conditions >= 1 and len(task.test_conditions) >= 1
    cost = task_cost(task, 0)
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(3, 10)), rng.normal(size=(3, 2)) * 30
    ee = np.zeros((3, 3))
    inputs = CostInputs(jnp.asarray(x), jnp.asarray(u), jnp.asarray(ee), jnp.zeros((3, 3, 10)))
    values = np.asarray(cost.value(inputs))
    expected = 0.5 * 2e-5 * np.sum(u * u, axis=1) + 0.5 * (x[:, 5] - 2.0) ** 2  # qvel[0] = v_x
    np.testing.assert_allclose(values, expected, rtol=1e-12)
    np.testing.assert_allclose([numpy_step_cost(task, ee[i], u[i], 0, x[i]) for i in range(3)],
                               expected, rtol=1e-12)


def _wave(agent, direction: float, seconds: float = 20.0):
    """Joint angles tracking a travelling wave (PD torques): head to tail for +1."""
    def policy(t, obs):
        q = np.sin(2 * np.pi * t * agent.dt + np.array([0.0, -direction * np.pi / 2]))
        return 100.0 * (q - obs.x[3:5]) - 10.0 * obs.x[8:10]

    return rollout(agent, policy, 0, horizon=int(seconds / agent.dt))


def test_strokes_push_the_body_through_the_fluid(task):
    agent = envs.make_agent(task)
    forward, backward = _wave(agent, +1.0), _wave(agent, -1.0)
    assert forward.X[-1, 0] > 2.0  # the goal is within reach of a simple gait
    assert backward.X[-1, 0] < -2.0
    still = rollout(agent, lambda t, obs: np.zeros(2), 0, horizon=100)
    assert np.abs(still.X[-1, :2]).max() < 0.05  # no stroke, no drift


def test_distance_is_what_is_left_of_the_goal(task):
    start = task.conditions[0].init_qpos[0]

    def at(x0):
        x = np.zeros(10)
        x[0] = start + x0
        return Observation(x=x, ee=np.zeros(3), ee_jac=np.zeros((3, 10)), condition=0)

    assert task.distance(at(0.5)) == pytest.approx(1.5)
    assert task.travelled(at(0.5)) == pytest.approx(0.5)
    assert task.distance(at(2.5)) == 0.0 and task.success(at(2.5))
    assert not task.success(at(1.9))
