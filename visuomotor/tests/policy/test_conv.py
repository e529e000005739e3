"""conv2d against XLA's convolution and its autodiff gradients (the independent
reference), over strides, odd sizes the stride leaves rows of, and non-square images."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from visuomotor.policy.conv import conv2d


def _xla(x, kernel, stride):
    return lax.conv_general_dilated(x, kernel, (stride, stride), "VALID",
                                    dimension_numbers=("NHWC", "HWIO", "NHWC"))


@pytest.mark.parametrize(("height", "width", "k", "channels", "filters", "stride"), [
    (20, 23, 7, 3, 4, 2),   # the first layer's shape, rows left over by the stride
    (21, 21, 7, 3, 5, 2),
    (13, 11, 5, 4, 3, 1),   # the later layers' shape
    (9, 9, 1, 2, 2, 1),
])
def test_values_and_gradients_equal_xla(height, width, k, channels, filters, stride):
    rng = np.random.default_rng(height + k)
    x = jnp.asarray(rng.normal(size=(3, height, width, channels)), jnp.float32)
    kernel = jnp.asarray(rng.normal(size=(k, k, channels, filters)), jnp.float32)
    # A nonlinear read-out, so that the output gradient differs from pixel to pixel.
    weights = jnp.asarray(rng.normal(size=_xla(x, kernel, stride).shape), jnp.float32)

    def loss(conv):
        return lambda x, kernel: jnp.sum(weights * jnp.sin(conv(x, kernel, stride)))

    def patches(x, kernel, stride):  # these small maps would take XLA's path on "auto"
        return conv2d(x, kernel, stride, kernel_gradient="patches")

    np.testing.assert_allclose(patches(x, kernel, stride), _xla(x, kernel, stride),
                               rtol=1e-5, atol=1e-4)
    ours = jax.grad(loss(patches), (0, 1))(x, kernel)
    reference = jax.grad(loss(_xla), (0, 1))(x, kernel)
    for mine, theirs in zip(ours, reference, strict=True):
        scale = float(jnp.max(jnp.abs(theirs)))
        np.testing.assert_allclose(mine, theirs, atol=1e-5 * scale)


def test_kernel_gradient_under_jit():
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.normal(size=(2, 12, 12, 3)), jnp.float32)
    kernel = jnp.asarray(rng.normal(size=(5, 5, 3, 2)), jnp.float32)
    grad = jax.jit(jax.grad(lambda k: jnp.sum(conv2d(x, k, 1, "patches") ** 2)))(kernel)
    reference = jax.grad(lambda k: jnp.sum(_xla(x, k, 1) ** 2))(kernel)
    np.testing.assert_allclose(grad, reference, rtol=1e-4, atol=1e-4)


def test_auto_takes_patches_for_large_maps_only_and_bad_choices_are_refused():
    kernel = jnp.ones((5, 5, 1, 1), jnp.float32)
    small, large = jnp.ones((1, 12, 12, 1), jnp.float32), jnp.ones((1, 30, 30, 1), jnp.float32)
    # The choice shows in the traced program: the patches' scan over the batch.
    def has_scan(x):
        return "scan" in str(jax.make_jaxpr(jax.grad(lambda k: conv2d(x, k).sum()))(kernel))
    assert not has_scan(small) and has_scan(large)
    with pytest.raises(ValueError, match="choose auto, patches or xla"):
        conv2d(small, kernel, 1, "fast")
