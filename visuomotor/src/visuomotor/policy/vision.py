"""The visuomotor network of the paper (Section 5.1): camera image and robot configuration
to torques, in Flax NNX (float32).

    image (H, W, 3) -> conv 7x7 stride 2 (64) -> conv 5x5 (32) -> conv 5x5 (32), ReLU,
    no padding (240 -> 117 -> 113 -> 109) -> a "head" that turns the 32 maps into features
    -> [features; robot configuration] -> 2 x 40 ReLU -> linear torques.

The paper's head is the spatial softmax: a softmax over each map's pixels, then the
expected image position of each channel (32 "feature points", 64 numbers). Section 6.3
compares it with three others on pose regression, all here (`HEADS`):

- "spatial_softmax": the expected (x, y) of each channel's softmax (the paper's);
- "softmax_fc": the same softmax, then a fully connected layer instead of the expectation;
- "fc": a fully connected layer on the ReLU maps;
- "maxpool_fc": 2x2 max pooling, then a fully connected layer.

The fully connected heads give as many features as the feature points (2 per channel),
so every head feeds the same layers after it. `VisionTrunk` is the convolutions and the
head (pose regression trains it with a linear read-out, `PoseRegressor`);
`VisuomotorNetwork` adds the robot configuration and the fully connected layers.

Observations are flat vectors, `[configuration (dC); image (H * W * 3) in 0..255]`, so
that a `GaussianPolicy`, its training and sampling treat them like any other state;
`split_observation` takes them apart and `visual_observation` builds them.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from visuomotor.policy.conv import conv2d
from visuomotor.policy.networks import MLP

HEADS = ("spatial_softmax", "softmax_fc", "fc", "maxpool_fc")
#: How the convolutions' kernel gradient is computed (`visuomotor.policy.conv.conv2d`):
#: "auto" everywhere but in benches/bench_conv.py, which times each way.
KERNEL_GRADIENT = "auto"
#: The smallest image side the three valid convolutions leave 2 x 2 maps of.
MIN_IMAGE_SIZE = 25


def image_coordinates(height: int, width: int) -> tuple[jax.Array, jax.Array]:
    """Pixel-centre coordinates (x along the width, y along the height), each in [-1, 1]:
    shapes (W,) and (H,)."""
    return jnp.linspace(-1.0, 1.0, width), jnp.linspace(-1.0, 1.0, height)


class SpatialSoftmax(nnx.Module):
    """Per-channel softmax over the pixels of feature maps and its expected position.

    `probabilities(maps)` (B, H, W, C) -> (B, H, W, C), each channel summing to one;
    `__call__(maps)` -> (B, 2C) feature points [x_1, y_1, x_2, y_2, ...] in [-1, 1].
    The softmax is of maps / temperature; the temperature is learned if asked (as a
    log, so that it stays positive); the trunks learn it, as the paper (Section 5.1)."""

    def __init__(self, *, temperature: float = 1.0, learn_temperature: bool = False) -> None:
        if temperature <= 0:
            raise ValueError(f"temperature = {temperature}: must be positive")
        log_t = jnp.asarray(np.log(temperature), jnp.float32)
        self.log_temperature = nnx.Param(log_t) if learn_temperature else nnx.Variable(log_t)

    def probabilities(self, maps: jax.Array) -> jax.Array:
        b, h, w, c = maps.shape
        logits = maps.reshape(b, h * w, c) / jnp.exp(self.log_temperature.get_value())
        return jax.nn.softmax(logits, axis=1).reshape(b, h, w, c)

    def __call__(self, maps: jax.Array) -> jax.Array:
        p = self.probabilities(maps)
        xs, ys = image_coordinates(maps.shape[1], maps.shape[2])
        expected_x = jnp.einsum("bhwc,w->bc", p, xs)
        expected_y = jnp.einsum("bhwc,h->bc", p, ys)
        return jnp.stack([expected_x, expected_y], axis=-1).reshape(maps.shape[0], -1)


def conv_output_size(size: int) -> int:
    """Side of the last feature maps for an input side `size` (valid convolutions)."""
    return ((size - 7) // 2 + 1) - 4 - 4


class VisionTrunk(nnx.Module):
    """Image (B, H, W, 3) in 0..255 -> features (B, 2 * filters[-1])."""

    def __init__(self, image_size: int, *, head: str = "spatial_softmax",
                 filters: Sequence[int] = (64, 32, 32), learn_temperature: bool = True,
                 rngs: nnx.Rngs) -> None:
        if head not in HEADS:
            raise ValueError(f"head {head!r}: choose one of {', '.join(HEADS)}")
        side = conv_output_size(image_size)
        if image_size < MIN_IMAGE_SIZE:
            raise ValueError(f"image_size {image_size}: the convolutions need at least "
                             f"{MIN_IMAGE_SIZE} pixels a side")
        f1, f2, f3 = filters
        conv = dict(padding="VALID", param_dtype=jnp.float32, dtype=jnp.float32, rngs=rngs)
        self.convs = nnx.List([nnx.Conv(3, f1, (7, 7), strides=(2, 2), **conv),
                               nnx.Conv(f1, f2, (5, 5), **conv),
                               nnx.Conv(f2, f3, (5, 5), **conv)])
        self.head = head
        self.image_size = image_size
        self.map_side = side
        self.features = 2 * f3
        self.softmax = SpatialSoftmax(learn_temperature=learn_temperature)
        if head != "spatial_softmax":
            flat_side = side // 2 if head == "maxpool_fc" else side
            self.dense = nnx.Linear(flat_side * flat_side * f3, self.features,
                                    param_dtype=jnp.float32, dtype=jnp.float32, rngs=rngs)

    def feature_maps(self, images: jax.Array) -> jax.Array:
        """The last convolution's ReLU maps (B, side, side, filters[-1])."""
        x = jnp.asarray(images, jnp.float32) / 255.0
        for conv, stride in zip(self.convs, (2, 1, 1), strict=True):
            # nnx.Conv holds the parameters; conv2d computes (its gradient is fast on CPU).
            x = jax.nn.relu(conv2d(x, conv.kernel.get_value(), stride, KERNEL_GRADIENT)
                            + conv.bias.get_value())
        return x

    def feature_points(self, images: jax.Array) -> jax.Array:
        """The spatial softmax's expected positions (B, C, 2) as (x, y) in [-1, 1], for
        any head (the fully connected heads do not use them)."""
        points = self.softmax(self.feature_maps(images))
        return points.reshape(points.shape[0], -1, 2)

    def __call__(self, images: jax.Array) -> jax.Array:
        maps = self.feature_maps(images)
        if self.head == "spatial_softmax":
            return self.softmax(maps)
        if self.head == "softmax_fc":
            flat = self.softmax.probabilities(maps)
        elif self.head == "maxpool_fc":
            flat = nnx.max_pool(maps, (2, 2), strides=(2, 2))
        else:
            flat = maps
        return self.dense(flat.reshape(flat.shape[0], -1))


def split_observation(observations: jax.Array, config_dim: int,
                      image_size: int) -> tuple[jax.Array, jax.Array]:
    """Flat observations (..., dC + S * S * 3) -> (configurations (B, dC), images
    (B, S, S, 3)), the leading axes flattened into B."""
    obs = jnp.asarray(observations, jnp.float32)
    expected = config_dim + image_size * image_size * 3
    if obs.shape[-1] != expected:
        raise ValueError(f"observations of size {obs.shape[-1]}: a configuration of "
                         f"{config_dim} and a {image_size}x{image_size} RGB image make "
                         f"{expected}")
    obs = obs.reshape(-1, expected)
    return obs[:, :config_dim], obs[:, config_dim:].reshape(-1, image_size, image_size, 3)


def visual_observation(configuration: np.ndarray, image: np.ndarray) -> np.ndarray:
    """The flat observation of one configuration (dC,) and one RGB image (S, S, 3)."""
    return np.concatenate([np.asarray(configuration, np.float64).ravel(),
                           np.asarray(image, np.float64).ravel()])


class VisuomotorNetwork(nnx.Module):
    """Flat observations [configuration; image] (..., dC + S*S*3) -> actions (..., dU)."""

    def __init__(self, image_size: int, config_dim: int, action_dim: int, *,
                 head: str = "spatial_softmax", filters: Sequence[int] = (64, 32, 32),
                 hidden: Sequence[int] = (40, 40), learn_temperature: bool = True,
                 rngs: nnx.Rngs) -> None:
        self.trunk = VisionTrunk(image_size, head=head, filters=filters,
                                 learn_temperature=learn_temperature, rngs=rngs)
        self.config_dim = config_dim
        self.mlp = MLP(self.trunk.features + config_dim, action_dim, hidden,
                       activation="relu", rngs=rngs)

    def __call__(self, observations: jax.Array) -> jax.Array:
        lead = jnp.shape(observations)[:-1]
        config, images = split_observation(observations, self.config_dim,
                                           self.trunk.image_size)
        out = self.mlp(jnp.concatenate([self.trunk(images), config], axis=-1))
        return out.reshape(*lead, out.shape[-1])


class PoseRegressor(nnx.Module):
    """The vision trunk with a linear read-out of a target pose (the paper's pretraining:
    images -> the target's 3-D points)."""

    def __init__(self, image_size: int, pose_dim: int, *, head: str = "spatial_softmax",
                 filters: Sequence[int] = (64, 32, 32), learn_temperature: bool = True,
                 rngs: nnx.Rngs) -> None:
        self.trunk = VisionTrunk(image_size, head=head, filters=filters,
                                 learn_temperature=learn_temperature, rngs=rngs)
        self.readout = nnx.Linear(self.trunk.features, pose_dim, param_dtype=jnp.float32,
                                  dtype=jnp.float32, rngs=rngs)

    def __call__(self, images: jax.Array) -> jax.Array:
        return self.readout(self.trunk(images))


def parameter_count(module: nnx.Module) -> int:
    """Trainable parameters of `module`."""
    return sum(int(np.prod(p.shape)) for p in jax.tree.leaves(nnx.state(module, nnx.Param)))
