"""Guided policy search with the visuomotor network: the agents render, the samples
carry their images, the network sees the cube only through them (its training and
evaluation on every scene: test_pipeline.py's smoke run)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor import envs
from visuomotor.algorithms import BADMMGPS
from visuomotor.config import from_dict

SIZE = 32


def _config(iterations=2, **gps):
    return from_dict({
        "name": "cube_visual", "task": "arm7_cube", "task_options": {"short": 6},
        "algorithm": {"iterations": iterations, "samples_per_condition": 3},
        "gps": {"method": "badmm", "network": "visuomotor", "image_size": SIZE,
                "hidden": [16], "train_steps": 30, **gps}})


def test_the_network_sees_the_cube_only_through_the_camera():
    algorithm = BADMMGPS(_config(iterations=1), envs.make("arm7_cube", short=6))
    state = algorithm.initial_state()
    batch = algorithm.sampler.sample(0, state.conditions[0].controller, 2,
                                     jax.random.PRNGKey(0))
    assert batch.images.shape == (2, 6, SIZE, SIZE, 3) and batch.images.dtype == np.uint8
    o = algorithm.inputs.of_batch(batch)
    assert o.shape == (2, 6, 32 + SIZE * SIZE * 3)  # the paper's 32-D configuration
    np.testing.assert_array_equal(o[..., :32], batch.x.astype(np.float32))
    # The same arm state over two cube positions: only the image differs, and so do the
    # (untrained) network's torques.
    first = algorithm.agent.reset(0)
    other = algorithm.agent.reset(8)
    np.testing.assert_array_equal(first.x, other.x)
    inputs = jnp.asarray(np.stack([algorithm.inputs.of_observation(obs)
                                   for obs in (first, other)]))
    actions = np.asarray(state.policy.mean(inputs))
    assert np.abs(actions[0] - actions[1]).max() > 1e-6
    algorithm.close()


def test_bad_network_settings_name_the_key():
    for gps, message in (({"network": "cnn"}, "gps.network = 'cnn' is not a choice here"),
                         ({"head": "softmax"}, "gps.head = 'softmax' is not a choice here"),
                         ({"image_size": 16}, "gps.image_size = 16")):
        with pytest.raises(ValueError, match=message):
            BADMMGPS(_config(**gps), envs.make("arm7_cube", short=6))


def test_batches_concatenate_with_and_without_images():
    """What the Ray sampler does with the chunks its actors send back."""
    from visuomotor.sampling import SampleBatch

    rng = np.random.default_rng(0)

    def batch(n, images):
        return SampleBatch(x=rng.normal(size=(n, 3, 4)), u=rng.normal(size=(n, 3, 2)),
                           ee=rng.normal(size=(n, 3, 6)), ee_jac=rng.normal(size=(n, 3, 6, 4)),
                           images=rng.integers(0, 255, (n, 3, 8, 8, 3), dtype=np.uint8)
                           if images else None)

    parts = [batch(2, True), batch(1, True)]
    whole = SampleBatch.concatenate(parts)
    assert whole.num_samples == 3
    np.testing.assert_array_equal(whole.images[2], parts[1].images[0])
    np.testing.assert_array_equal(whole.x[:2], parts[0].x)
    assert SampleBatch.concatenate([batch(1, False), batch(2, False)]).images is None


def test_random_rollout_scenes_change_the_images_not_the_physics():
    """`rollout_scenes = "random"`: each sampling of a condition in a scene of its own,
    drawn from the key (the same key, the same scene); states and torques as in the
    task's scene; afterwards the condition shows its own scene again."""
    key = jax.random.PRNGKey(3)
    plain = BADMMGPS(_config(iterations=1), envs.make("arm7_cube", short=6))
    randomised = BADMMGPS(_config(iterations=1, rollout_scenes="random"),
                          envs.make("arm7_cube", short=6))
    controller = plain.initial_state().conditions[2].controller
    no_clock = lambda stage, f, *args: f(*args)  # noqa: E731
    batches = [a.sample(2, controller, k, no_clock)
               for a, k in ((plain, key), (randomised, key), (randomised, key),
                            (randomised, jax.random.PRNGKey(4)))]
    np.testing.assert_allclose(batches[1].x, batches[0].x, atol=1e-9)
    assert np.abs(batches[1].images.astype(int) - batches[0].images).mean() > 5
    np.testing.assert_array_equal(batches[2].images, batches[1].images)
    assert np.abs(batches[3].images.astype(int) - batches[1].images).mean() > 5
    np.testing.assert_array_equal(randomised.agent.reset(2).image, plain.agent.reset(2).image)
    plain.close()
    randomised.close()
    with pytest.raises(ValueError, match=r"sampling\.workers = 0"):
        BADMMGPS(_config(rollout_scenes="random", network="full_state"),
                 envs.make("arm7_cube", short=6))
