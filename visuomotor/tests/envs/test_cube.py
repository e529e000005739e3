"""The shape-sorting cube task (arm7_cube): the region and conditions of the paper, its
cost, a block that fits the hole, camera images that are deterministic, and distractor
scenes that change the images but not the physics or the policy's state."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from scipy.optimize import least_squares

from visuomotor import envs
from visuomotor.costs import task_cost
from visuomotor.envs import rollout
from visuomotor.envs.scenes import CLEARANCE, SCENES, SceneSetter, random_scene

SIZE = (48, 48)


@pytest.fixture(scope="module")
def task():
    return envs.make("arm7_cube")


@pytest.fixture(scope="module")
def agents(task):
    train = envs.make_agent(task, image_size=SIZE)
    test = envs.make_agent(task.test_split(), image_size=SIZE)
    yield train, test
    train.close()
    test.close()


def test_sizes_and_the_nine_training_positions_over_16_by_10_cm(task):
    assert (task.dX, task.dU, task.dE, task.T, task.dt) == (32, 7, 18, 100, 0.05)
    holes = np.array([c.hole_pos for c in task.conditions])
    assert len(holes) == 9 and len({tuple(h) for h in holes}) == 9
    span = holes.max(axis=0) - holes.min(axis=0)
    np.testing.assert_allclose(span, [0.16, 0.10, 0.0], atol=1e-12)
    assert len(np.unique(holes[:, 0])) == 3 and len(np.unique(holes[:, 1])) == 3  # 3 x 3
    new = [c for c in task.test_conditions if c.scene == "plain"]
    new_holes = np.array([c.hole_pos for c in new])
    assert len(new) == 4
    assert all(np.linalg.norm(holes - h, axis=1).min() > 0.02 for h in new_holes)
    assert np.all((new_holes >= holes.min(axis=0)) & (new_holes <= holes.max(axis=0)))
    scenes = [c.scene for c in task.test_conditions if c.scene != "plain"]
    assert sorted(set(scenes)) == sorted(set(SCENES) - {"plain"}) and len(scenes) == 12
    for c in task.test_conditions:
        if c.scene != "plain":
            assert c.hole_pos in {tuple(h) for h in holes}  # distractors at training spots


def test_the_cost_is_the_papers_l2_plus_log(task, numpy_step_cost):
    c = task.cost
    assert (c.penalty, c.l2, c.log, c.wu) == ("log", 1e-3, 1.0, 2e-2)
    rng = np.random.default_rng(0)
    ee = task.target(3) + 0.05 * rng.normal(size=task.dE)
    u = rng.normal(size=task.dU)
    d = task.ee_weights() * (ee - task.target(3))
    expected = 1e-3 * d @ d + np.log(1e-5 + d @ d) + 1e-2 * u @ u
    assert numpy_step_cost(task, ee, u, 3) == pytest.approx(expected, rel=1e-12)
    # The JAX cost the trajectory optimiser differentiates agrees with the reference.
    from visuomotor.costs import CostInputs

    jac = np.zeros((task.dE, task.dX))
    inputs = CostInputs(x=jnp.zeros((1, task.dX)), u=jnp.asarray(u)[None],
                        ee=jnp.asarray(ee)[None], ee_jac=jnp.asarray(jac)[None])
    value = float(task_cost(task, 3).value(inputs)[0])
    assert value == pytest.approx(expected, rel=1e-9)


def test_the_block_fits_the_hole_at_the_target(task, agents):
    """Inverse kinematics to the target points of a training and a new position: the
    points reach their targets, nothing touches, and the task counts it a success."""
    agent = agents[0]
    for split_agent, c in ((agent, 0), (agents[1], 1)):
        split = split_agent.task
        target = split.target(c)[:9]
        split_agent.reset(c)
        q0 = np.asarray(split.conditions[c].init_qpos)

        def residual(q, split_agent=split_agent, target=target):
            return split_agent.set_state(q, np.zeros(7)).ee[:9] - target

        q = least_squares(residual, q0).x
        obs = split_agent.set_state(q, np.zeros(7))
        np.testing.assert_allclose(obs.ee[:9], target, atol=2e-4)
        assert split_agent.data.ncon == 0  # 1 cm clearance on each side
        assert split.success(obs) and split.distance(obs) < 1e-3


def test_the_holes_mouth_is_bevelled_2_cm_at_45_degrees(task):
    """Vertical rays down onto the cube, across the hole's axis in x and in y: the floor
    (0.00) within 3 cm of the axis, the bevel's 45 degree slope (z = a + 0.03 at a from
    the axis) from 3 to 5 cm, the walls' flat top (0.08) beyond."""
    model = envs.make_agent(task).model
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, task.hole_body)
    model.body_pos[body] = task.hole_bottom(4)
    mujoco.mj_forward(model, data)
    geom = np.zeros(1, np.int32)
    for axis in (0, 1):
        for a in (-0.07, -0.045, -0.035, -0.02, 0.0, 0.025, 0.04, 0.048, 0.06):
            start = task.hole_bottom(4) + np.array([0.0, 0.0, 0.3])
            start[axis] += a
            along = mujoco.mj_ray(model, data, start, np.array([0.0, 0.0, -1.0]), None, 1,
                                  -1, geom)
            height = 0.3 - along
            expected = 0.0 if abs(a) < 0.03 else min(abs(a) + 0.03, 0.08)
            assert height == pytest.approx(expected, abs=1e-6), (axis, a)  # float32 meshes


def test_the_policy_state_is_the_same_at_every_cube_position(task, agents):
    """The controllers' state has the arm and the block, never the cube: every start
    looks the same to a full-state policy, so only the image can tell where to go."""
    train, test = agents
    starts = [train.reset(c) for c in range(task.num_conditions)]
    starts += [test.reset(c) for c in range(len(task.test_conditions))]
    for obs in starts[1:]:
        np.testing.assert_array_equal(obs.x, starts[0].x)
    assert np.abs(starts[0].image.astype(int) - starts[2].image.astype(int)).mean() > 0.5


def test_images_are_deterministic_for_a_fixed_state(task, agents):
    train = agents[0]
    q = np.asarray(task.conditions[0].init_qpos) + 0.1
    train.reset(4)
    first = train.set_state(q, np.zeros(7)).image
    train.set_state(q + 0.3, np.zeros(7))  # render something else in between
    again = train.set_state(q, np.zeros(7)).image
    np.testing.assert_array_equal(first, again)
    other = envs.make_agent(task, image_size=SIZE)  # and in a fresh simulator
    other.reset(4)
    np.testing.assert_array_equal(other.set_state(q, np.zeros(7)).image, first)
    other.close()


def test_distractor_scenes_change_the_images_not_the_physics(task, agents):
    train, test = agents
    plain_index = 0
    spot = task.conditions[plain_index].hole_pos
    torques = np.random.default_rng(0).normal(size=(6, task.dU))
    plain = rollout(train, lambda t, o: torques[t], plain_index, horizon=6)
    seen = {"plain": plain.images[0]}
    for c, cond in enumerate(test.task.conditions):
        if cond.scene == "plain" or cond.hole_pos != spot:
            continue
        r = rollout(test, lambda t, o: torques[t], c, horizon=6)
        np.testing.assert_array_equal(r.X, plain.X)
        diff = np.abs(r.images[0].astype(int) - plain.images[0].astype(int)).mean()
        assert diff > 2.0, cond.scene
        seen[cond.scene] = r.images[0]
    assert sorted(seen) == sorted(SCENES)
    # The plain scene comes back after a distractor one (scenes restore the model).
    again = rollout(train, lambda t, o: torques[t], plain_index, horizon=1)
    np.testing.assert_array_equal(again.images[0], plain.images[0])


def test_an_unknown_scene_is_refused(task):
    bad = task.replace(conditions=(task.conditions[0].__class__(
        init_qpos=task.conditions[0].init_qpos, scene="foggy"),))
    agent = envs.make_agent(bad)
    with pytest.raises(ValueError, match="scene 'foggy': choose one of plain, distractors"):
        agent.reset(0)
    agent.close()
    assert mujoco.mj_name2id(agent.model, mujoco.mjtObj.mjOBJ_GEOM, "clutter_mug") >= 0


def _setter_at(task, hole_pos):
    """A scene setter on a fresh model with the cube at `hole_pos`."""
    model = envs.make_agent(task).model
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, task.hole_body)
    model.body_pos[body] = hole_pos
    return model, SceneSetter(model, body), model.geom_bodyid == body


def test_the_papers_distractors_keep_clutter_10_cm_from_the_cube_and_its_colour(task):
    """Section 6.2's test: clutter visually apart from the target, the target unchanged;
    our "clutter" scene, the harder one, comes closer."""
    closest_clutter, closest_distractor = np.inf, np.inf
    for cond in task.test_conditions:
        model, setter, cube = _setter_at(task, cond.hole_pos)
        nominal = model.geom_rgba[cube].copy()
        setter.apply("distractors")
        gaps = setter.clutter_gaps()
        assert len(gaps) == 4 and min(gaps.values()) >= CLEARANCE, gaps
        np.testing.assert_array_equal(model.geom_rgba[cube], nominal)
        closest_distractor = min(closest_distractor, *gaps.values())
        setter.apply("clutter")
        closest_clutter = min(closest_clutter, *setter.clutter_gaps().values())
    assert closest_clutter < closest_distractor - 0.05


def test_randomised_scenes_vary_all_but_the_cube_and_keep_clutter_away(task, agents):
    rng = np.random.default_rng(1)
    low = np.min([c.hole_pos for c in task.conditions], axis=0)
    high = np.max([c.hole_pos for c in task.conditions], axis=0)
    shown = 0
    for seed in range(40):
        model, setter, cube = _setter_at(task, rng.uniform(low, high))
        nominal = model.geom_rgba.copy()
        setter.apply(random_scene(seed))
        gaps = setter.clutter_gaps()
        shown += len(gaps)
        assert all(gap >= CLEARANCE for gap in gaps.values()), (seed, gaps)
        np.testing.assert_array_equal(model.geom_rgba[cube], nominal[cube])
        assert np.abs(model.geom_rgba[~cube, :3] - nominal[~cube, :3]).max() > 0.1
    assert 40 < shown < 120  # each of the 4 objects shown about half the time
    # Deterministic per seed, different across seeds, and never the physics.
    scenes = [random_scene(3), random_scene(3), random_scene(4)]
    split = task.replace(conditions=tuple(
        task.conditions[0].__class__(init_qpos=task.conditions[0].init_qpos,
                                     hole_pos=task.conditions[0].hole_pos, scene=s)
        for s in scenes), test_conditions=())
    agent = envs.make_agent(split, image_size=SIZE)
    torques = np.random.default_rng(0).normal(size=(4, task.dU))
    runs = [rollout(agent, lambda t, o: torques[t], c, horizon=4) for c in range(3)]
    agent.close()
    np.testing.assert_array_equal(runs[0].images, runs[1].images)
    assert np.abs(runs[0].images[0].astype(int) - runs[2].images[0].astype(int)).mean() > 2
    plain = rollout(agents[0], lambda t, o: torques[t], 0, horizon=4)
    for r in runs:
        np.testing.assert_array_equal(r.X, plain.X)
    with pytest.raises(ValueError, match="random:<integer seed>"):
        setter.apply("random:x")
