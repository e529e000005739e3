"""The visuomotor network: the spatial softmax, the four heads of Section 6.3, gradients
end to end, the flat [configuration; image] observations, and the Gaussian policy around
it (only the configuration standardised; checkpoints)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from flax import nnx

from visuomotor.policy import GaussianPolicy, TrainingSettings, fit
from visuomotor.policy.vision import (
    HEADS,
    PoseRegressor,
    SpatialSoftmax,
    VisionTrunk,
    VisuomotorNetwork,
    conv_output_size,
    image_coordinates,
    parameter_count,
    split_observation,
    visual_observation,
)

SIZE = 32  # maps of 5x5 after the three convolutions: fast enough for unit tests


def _observations(n, config_dim=4, size=SIZE, seed=0):
    rng = np.random.default_rng(seed)
    return np.stack([visual_observation(rng.normal(size=config_dim),
                                        rng.integers(0, 256, (size, size, 3)))
                     for _ in range(n)])


def test_spatial_softmax_gives_a_probability_map_per_channel():
    maps = jax.random.normal(jax.random.PRNGKey(0), (2, 7, 9, 3)) * 4.0
    p = SpatialSoftmax().probabilities(maps)
    assert p.shape == maps.shape
    assert float(p.min()) >= 0.0
    np.testing.assert_allclose(np.asarray(p.sum(axis=(1, 2))), 1.0, rtol=1e-5)


def test_expected_coordinates_of_a_one_hot_map_are_that_pixels_coordinates():
    h, w = 7, 9
    maps = np.full((1, h, w, 2), -1e4, np.float32)
    maps[0, 2, 6, 0] = 0.0  # channel 0: row 2, column 6
    maps[0, 5, 1, 1] = 0.0  # channel 1: row 5, column 1
    points = np.asarray(SpatialSoftmax()(jnp.asarray(maps)))
    xs, ys = (np.asarray(a) for a in image_coordinates(h, w))
    np.testing.assert_allclose(points[0], [xs[6], ys[2], xs[1], ys[5]], atol=1e-6)
    assert xs[0] == -1.0 and xs[-1] == 1.0 and ys[0] == -1.0 and ys[-1] == 1.0


def test_a_uniform_map_points_at_the_image_centre_and_temperature_sharpens():
    maps = jnp.zeros((1, 5, 5, 1))
    np.testing.assert_allclose(np.asarray(SpatialSoftmax()(maps)), 0.0, atol=1e-6)
    peaked = jnp.asarray(np.arange(25, dtype=np.float32).reshape(1, 5, 5, 1) / 25)
    flat = SpatialSoftmax(temperature=10.0).probabilities(peaked)
    sharp = SpatialSoftmax(temperature=0.002).probabilities(peaked)
    assert float(sharp.max()) > 0.99 > float(flat.max())
    with pytest.raises(ValueError, match="positive"):
        SpatialSoftmax(temperature=0.0)


def test_the_papers_network_has_about_92000_parameters_86000_in_the_convolutions():
    # The paper's 32-D configuration: 7 angles, 3 end-effector points, their velocities.
    net = VisuomotorNetwork(240, 32, 7, rngs=nnx.Rngs(0))
    conv = (7 * 7 * 3 * 64 + 64) + (5 * 5 * 64 * 32 + 32) + (5 * 5 * 32 * 32 + 32)
    temperature = 1  # learned, as the paper's
    dense = (64 + 32) * 40 + 40 + 40 * 40 + 40 + 40 * 7 + 7
    assert conv_output_size(240) == 109  # the paper's 109x109 maps
    assert parameter_count(net.trunk) == conv + temperature == 86_337
    assert parameter_count(net) == conv + temperature + dense == 92_144


@pytest.mark.parametrize("head", HEADS)
def test_every_head_maps_observations_to_actions_with_gradients_end_to_end(head):
    net = VisuomotorNetwork(SIZE, 4, 2, head=head, rngs=nnx.Rngs(0))
    obs = jnp.asarray(_observations(3))
    assert net(obs).shape == (3, 2)
    assert net(obs[0]).shape == (2,)
    assert net(obs.reshape(1, 3, -1)).shape == (1, 3, 2)

    def loss(model, o):
        return jnp.sum(model(o) ** 2)

    grads = nnx.grad(loss)(net, obs)
    first_conv = grads.trunk.convs[0].kernel.get_value()
    last_layer = grads.mlp.layers[len(net.mlp.layers) - 1].kernel.get_value()
    assert float(jnp.abs(first_conv).sum()) > 0.0
    assert float(jnp.abs(last_layer).sum()) > 0.0
    pixels = jax.grad(lambda o: jnp.sum(net(o) ** 2))(obs)[:, 4:]
    assert float(jnp.abs(pixels).sum()) > 0.0  # the image reaches the torques


def test_bad_sizes_are_refused_with_the_fix():
    with pytest.raises(ValueError, match="head 'softmax'"):
        VisionTrunk(SIZE, head="softmax", rngs=nnx.Rngs(0))
    with pytest.raises(ValueError, match="at least 25 pixels"):
        VisionTrunk(16, rngs=nnx.Rngs(0))
    with pytest.raises(ValueError, match=r"configuration of 4 and a 32x32 RGB image make 3076"):
        split_observation(np.zeros((2, 100)), 4, SIZE)


def test_observations_split_back_into_configuration_and_image():
    rng = np.random.default_rng(1)
    config, image = rng.normal(size=5), rng.integers(0, 256, (SIZE, SIZE, 3))
    c, im = split_observation(visual_observation(config, image)[None], 5, SIZE)
    np.testing.assert_allclose(np.asarray(c[0]), config, rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(im[0]), image)


def test_policy_standardises_the_configuration_only_and_round_trips(tmp_path):
    policy = GaussianPolicy.visuomotor(SIZE, 4, 2, seed=0)
    obs = _observations(20)
    obs[:, :4] = obs[:, :4] * 3.0 + 5.0
    policy.set_normalization(obs)
    mean, scale = (np.asarray(v.get_value()) for v in (policy.obs_mean, policy.obs_scale))
    np.testing.assert_allclose(mean[:4], obs[:, :4].mean(axis=0), rtol=1e-4)
    np.testing.assert_allclose(scale[:4], obs[:, :4].std(axis=0), rtol=1e-4)
    assert not mean[4:].any() and (scale[4:] == 1.0).all()  # pixels as they are

    path = tmp_path / "policy.npz"
    policy.save(path)
    loaded = GaussianPolicy.load(path)
    np.testing.assert_array_equal(np.asarray(loaded.mean(obs)), np.asarray(policy.mean(obs)))


@pytest.mark.slow
def test_pose_regression_learns_where_a_bright_spot_is():
    """The spatial softmax finds a spot: regression on 64 images of a white square on
    black, its centre in [-1, 1]^2, brings the error well below guessing the mean."""
    rng = np.random.default_rng(0)
    n, size = 64, SIZE
    images = np.zeros((n, size, size, 3), np.float32)
    centres = rng.integers(4, size - 4, (n, 2))
    for i, (r, c) in enumerate(centres):
        images[i, r - 3:r + 3, c - 3:c + 3] = 255.0
    targets = jnp.asarray((centres[:, ::-1] / (size - 1)) * 2 - 1, jnp.float32)  # (x, y)
    model = PoseRegressor(size, 2, rngs=nnx.Rngs(0))
    optimizer = nnx.Optimizer(model, optax.adam(3e-3), wrt=nnx.Param)

    @nnx.jit
    def step(model, optimizer, images, targets):
        def loss(m):
            return jnp.mean((m(images) - targets) ** 2)
        value, grads = nnx.value_and_grad(loss)(model)
        optimizer.update(model, grads)
        return value

    images = jnp.asarray(images)
    for _ in range(300):
        step(model, optimizer, images, targets)
    error = float(jnp.mean((model(images) - targets) ** 2))
    baseline = float(jnp.mean((targets - targets.mean(axis=0)) ** 2))
    assert error < 0.1 * baseline


def test_the_policy_trains_on_visual_observations():
    policy = GaussianPolicy.visuomotor(SIZE, 4, 2, seed=0)
    obs = jnp.asarray(_observations(16))
    targets = jnp.asarray(np.random.default_rng(2).normal(size=(16, 2)))
    precisions = jnp.broadcast_to(jnp.eye(2), (16, 2, 2))
    losses = fit(policy, obs, targets, precisions, TrainingSettings(steps=60, batch_size=None))
    assert losses[-1] < 0.5 * losses[0]


def test_feature_points_are_drawn_where_they_point():
    from visuomotor.viz import draw_feature_points

    image = np.zeros((10, 20, 3), np.uint8)
    drawn = draw_feature_points(image, np.array([[-1.0, -1.0], [1.0, 1.0]]), scale=4)
    assert drawn.shape == (40, 80, 3)
    assert drawn[2, 2].any() and drawn[37, 77].any()  # top-left and bottom-right pixels
    assert not drawn[20, 40].any()  # nothing in between
    assert not (drawn[2, 2] == drawn[37, 77]).all()  # one colour per point
    trunk = VisionTrunk(SIZE, rngs=nnx.Rngs(0))
    points = trunk.feature_points(jnp.asarray(_observations(2)[:, 4:].reshape(2, SIZE, SIZE, 3)))
    assert points.shape == (2, 32, 2) and float(jnp.abs(points).max()) <= 1.0
