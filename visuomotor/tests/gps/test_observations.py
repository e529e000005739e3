"""What each network sees: the state alone, the state and its target, and the refusals
where a task has no target to show."""

from __future__ import annotations

import numpy as np
import pytest

from visuomotor import envs
from visuomotor.config import GPSConfig
from visuomotor.gps.observations import policy_inputs
from visuomotor.sampling import SampleBatch


def _batch(x: np.ndarray) -> SampleBatch:
    n, t, _ = x.shape
    return SampleBatch(x=x, u=np.zeros((n, t, 1)), ee=np.zeros((n, t, 3)),
                       ee_jac=np.zeros((n, t, 3, x.shape[-1])))


def test_state_and_target_appends_each_conditions_target_to_every_step():
    task = envs.make("octopus", horizon=5)
    inputs = policy_inputs(GPSConfig(network="state_and_target"), task)
    assert inputs.size(task.dX) == task.dX + 3 and not inputs.visual
    x = np.random.default_rng(0).normal(size=(2, 5, task.dX))
    seen = [inputs.of_batch(_batch(x), inputs.target(task, c)) for c in (0, 1)]
    for c, o in enumerate(seen):
        assert o.shape == (2, 5, task.dX + 3)
        np.testing.assert_array_equal(o[..., :task.dX], x)  # the state, untouched
        np.testing.assert_array_equal(o[..., task.dX:],
                                      np.broadcast_to(task.target(c), (2, 5, 3)))
    assert not np.array_equal(seen[0], seen[1])  # the two targets tell them apart
    # The state network sees x alone: the same at both targets.
    blind = policy_inputs(GPSConfig(network="mlp"), task)
    assert blind.size(task.dX) == task.dX and blind.target(task, 1) is None
    np.testing.assert_array_equal(blind.of_batch(_batch(x)), x)


def test_state_and_target_needs_a_task_with_a_target_and_the_target():
    with pytest.raises(ValueError, match=r"'swimmer' has none.*Fix: use network = 'mlp'"):
        policy_inputs(GPSConfig(network="state_and_target"), envs.make("swimmer"))
    task = envs.make("octopus", horizon=5)
    inputs = policy_inputs(GPSConfig(network="state_and_target"), task)
    x = np.zeros((1, 5, task.dX))
    with pytest.raises(ValueError, match="beside the state: pass the target's 3 coordinates"):
        inputs.of_batch(_batch(x))
    with pytest.raises(ValueError, match=r"not \(2,\)"):
        inputs.of_batch(_batch(x), np.zeros(2))
