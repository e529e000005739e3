"""Demonstrations by iLQG continuation: the stages' targets, and that the controller
reproduces the last stage's trajectory."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from visuomotor import envs
from visuomotor.algorithms.demonstrations import (
    DemonstrationSettings,
    demonstration,
    holding_controller,
    staged_targets,
)
from visuomotor.envs import rollout
from visuomotor.sampling import controller_policy


def test_the_targets_move_from_holding_the_start_to_the_task_target():
    task = envs.make("walker")
    x0 = envs.make_agent(task).reset(0).x
    targets = np.asarray(staged_targets(task, x0, 3))
    assert targets.shape == (4, 18)
    assert targets[0, 9] == 0.0 and targets[0, 1] == pytest.approx(1.2)  # stand still
    np.testing.assert_allclose(targets[:, 9], [0.0, 0.7, 1.4, 2.1])
    np.testing.assert_allclose(targets[-1], task.demonstration_cost.state_target)
    with pytest.raises(ValueError, match="state cost"):
        demonstration(envs.make("peg2d", short=True), 0)


def test_the_holding_controller_is_pd_toward_the_start():
    task = envs.make("walker", short=True)
    ctrl = holding_controller(task, 0, 100.0, 10.0)
    x0 = envs.make_agent(task).reset(0).x
    u = np.asarray(ctrl.K[0]) @ x0 + np.asarray(ctrl.k[0])
    np.testing.assert_allclose(u, 0.0, atol=1e-9)  # at the start pose: no torque
    x = x0.copy()
    x[3] += 0.1  # the left hip bent by 0.1 rad: 10 N m back
    assert (np.asarray(ctrl.K[0]) @ x + np.asarray(ctrl.k[0]))[0] == pytest.approx(-10.0)


@pytest.mark.slow
def test_a_short_demonstration_stands_and_reproduces_its_trajectory():
    """One second of the walker: the first stage balances it where joint PD alone lets
    it fall; the controller, rolled out without noise, retraces iLQG's nominal."""
    task = envs.make("walker", short=100)
    stages = []
    ctrl, results = demonstration(task, 0, DemonstrationSettings(stages=1, iterations=10),
                                  progress=lambda s, r: stages.append(s))
    assert stages == [0, 1] and len(results) == 2
    assert results[0].costs[-1] < results[0].costs[0]
    out = rollout(envs.make_agent(task), controller_policy(ctrl, np.zeros((task.T, task.dU))), 0)
    np.testing.assert_allclose(out.X, results[-1].trajectory.x, atol=1e-6)
    assert out.X[:, 1].min() > task.fall_height  # still up after a second


def test_a_cached_demonstration_is_made_once_and_keyed_on_its_settings(tmp_path, monkeypatch):
    from visuomotor.algorithms.demonstrations import CACHE_ENV, cached_demonstration

    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    task = envs.make("walker", short=20)
    settings = DemonstrationSettings(stages=1, iterations=2)
    first = cached_demonstration(task, 0, settings)
    files = sorted(tmp_path.iterdir())
    assert len(files) == 1 and files[0].name.startswith("walker-0-")
    again = cached_demonstration(task, 0, settings)
    np.testing.assert_array_equal(again.K, first.K)
    np.testing.assert_array_equal(again.k, first.k)
    cached_demonstration(task, 0, DemonstrationSettings(stages=1, iterations=2,
                                                        track_position=10.0))
    assert len(list(tmp_path.iterdir())) == 2  # other settings, another demonstration
    monkeypatch.setenv(CACHE_ENV, "off")
    cached_demonstration(task, 0, settings)
    assert len(list(tmp_path.iterdir())) == 2
