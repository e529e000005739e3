"""The octopus arm: the paper's sizes and cost, a model file that is the generator's
output, muscles that bend the arm the way their side says, and a tip Jacobian that
matches finite differences."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from visuomotor import envs
from visuomotor.envs import octopus_model
from visuomotor.envs.task import ASSETS


@pytest.fixture(scope="module")
def task():
    return envs.make("octopus")


@pytest.fixture(scope="module")
def agent(task):
    return envs.make_agent(task)


def test_sizes_and_cost_are_the_papers(task, agent):
    # 6 four-sided chambers, 25 DoF, 50-D state; wu 1e-3, wp 1 on the tip's distance
    assert (task.nq, task.dX) == (25, 50)
    assert task.dU == 3 * octopus_model.CHAMBERS + 1 == 19
    assert task.cost.wu == 1e-3 and task.cost.wp == 1.0 and task.cost.penalty == "l12"
    assert agent.model.ntendon == 5 * octopus_model.CHAMBERS  # 18 muscles, 12 diagonals
    # the fixed edge: its two corners are the base's, which only turns
    assert agent.model.jnt_type[0] == 3  # hinge (mjJNT_HINGE)
    assert all(t == 2 for t in agent.model.jnt_type[1:])  # slides (mjJNT_SLIDE)


def test_the_model_file_is_the_generators_output():
    committed = (ASSETS / "octopus.xml").read_text()
    assert committed == octopus_model.octopus_mjcf(), (
        "assets/octopus.xml differs from visuomotor.envs.octopus_model: regenerate it with "
        "`python -m visuomotor.envs.octopus_model > .../assets/octopus.xml`")


def _hold(agent, u, steps=60):
    obs = agent.reset(0)
    for _ in range(steps):
        obs = agent.step(u)
    return obs


def test_at_rest_the_arm_stays_straight(task, agent):
    obs = _hold(agent, np.zeros(task.dU))
    np.testing.assert_allclose(obs.ee[:2], [6 * octopus_model.CHAMBER_LENGTH,
                                            octopus_model.TIP_WIDTH / 2], atol=1e-9)
    assert task.distance(obs) > 0.5  # both targets need the arm bent


@pytest.mark.parametrize("side,sign", [("dorsal", 1), ("ventral", -1)])
def test_contracting_one_side_bends_the_arm_towards_it(task, agent, side, sign):
    u = np.zeros(task.dU)
    u[[octopus_model.MUSCLES.index(f"{side}_{i}") for i in range(1, 7)]] = 1.0
    tip = _hold(agent, u).ee
    assert sign * tip[1] > 0.3  # curled well over to that side
    assert tip[0] < 1.2  # and shorter along x


def test_the_base_turns_the_whole_arm(task, agent):
    u = np.zeros(task.dU)
    u[-1] = 1.0
    obs = _hold(agent, u, steps=400)  # 20 s: the arm drags through the water
    assert obs.x[0] == pytest.approx(octopus_model.BASE_TORQUE / octopus_model.BASE_STIFFNESS,
                                     rel=0.1)  # settles near where torque meets the spring
    assert obs.ee[1] > 0.5


@pytest.mark.slow
def test_every_target_is_reachable_by_ilqg_with_the_true_model(task):
    from visuomotor.reproduce.ilqg_line import ilqg_reference

    result = ilqg_reference("octopus", iterations=10, horizon=40)  # 2 s
    assert max(result["final_distance"]) < task.success_threshold


def test_tip_jacobian_matches_finite_differences(task, agent):
    rng = np.random.default_rng(0)
    q0, v0 = rng.normal(scale=0.05, size=25), rng.normal(size=25)
    agent.reset(0)
    J = agent.set_state(q0, v0).ee_jac
    eps, fd = 1e-6, np.zeros((3, 25))
    for i in range(25):
        dq = np.zeros(25)
        dq[i] = eps
        fd[:, i] = (agent.set_state(q0 + dq, v0).ee - agent.set_state(q0 - dq, v0).ee) / (2 * eps)
    np.testing.assert_allclose(J[:, :25], fd, atol=1e-6)
