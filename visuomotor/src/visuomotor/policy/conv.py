"""A valid 2-D convolution (NHWC images, HWIO kernels) whose kernel gradient is a
matrix product.

Why by hand: XLA's CPU backend runs the convolution that autodiff derives for the
kernel's gradient (the batch as its features, a window as large as the output) on a slow
generic path. Measured on this machine (one core, batch 25, conv2 of the 240 px trunk):
4.8 s by autodiff against 1.4-1.8 s for the forward; one image at a time as that image's
patches (positions, kh * kw * C) transposed times its output gradient, in a scan over
the batch, 0.96 s. The whole trunk's gradient: 0.54 -> 0.29 s at 64 px, 10.9 -> 5.5 s
at 240 px. The forward and the input's gradient stay XLA convolutions (the latter a
forward one: the output gradient, spaced by the stride and padded by the kernel, with
the flipped, transposed kernel), which XLA runs well.

On other backends (a GPU), and for small maps where the scan's steps cost more than
they save, `conv2d` is XLA's convolution with autodiff. The values equal XLA's to
float32 rounding (tests/policy/test_conv.py).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

_DIMS = ("NHWC", "HWIO", "NHWC")


#: Below this many output positions per image, the scan's per-image steps cost more than
#: they save: at 32 px (maps of 13, 9 and 5 a side) the trunk's gradient took 0.040 s by
#: patches against XLA's 0.034; at 48 px (21, 17, 13) 0.179 against 0.221.
MIN_PATCH_POSITIONS = 256


def conv2d(x: jax.Array, kernel: jax.Array, stride: int = 1,
           kernel_gradient: str = "auto") -> jax.Array:
    """Valid convolution of x (B, H, W, C) with kernel (kh, kw, C, K) at `stride`:
    (B, (H - kh) // stride + 1, (W - kw) // stride + 1, K).

    `kernel_gradient`: "patches" (this module's), "xla" (autodiff of XLA's), or "auto":
    patches on the CPU where the output has at least `MIN_PATCH_POSITIONS` positions."""
    if kernel_gradient not in ("auto", "patches", "xla"):
        raise ValueError(f"kernel_gradient {kernel_gradient!r}: choose auto, patches or xla")
    if kernel_gradient == "auto":
        positions = (_output_side(x.shape[1], kernel.shape[0], stride)
                     * _output_side(x.shape[2], kernel.shape[1], stride))
        use_patches = jax.default_backend() == "cpu" and positions >= MIN_PATCH_POSITIONS
    else:
        use_patches = kernel_gradient == "patches"
    if use_patches:
        return _conv_fast_kernel_grad(x, kernel, stride)
    return _forward(x, kernel, stride)


def _output_side(side: int, k: int, stride: int) -> int:
    return (side - k) // stride + 1


def _patches(image: jax.Array, kh: int, kw: int, stride: int) -> jax.Array:
    """One image (H, W, C) -> its patches (Ho * Wo, kh * kw * C), offset-major."""
    ho, wo = _output_side(image.shape[0], kh, stride), _output_side(image.shape[1], kw, stride)
    windows = [lax.slice(image, (i, j, 0),
                         (i + stride * (ho - 1) + 1, j + stride * (wo - 1) + 1, image.shape[2]),
                         (stride, stride, 1))
               for i in range(kh) for j in range(kw)]
    return jnp.concatenate(windows, axis=-1).reshape(ho * wo, -1)


def _forward(x: jax.Array, kernel: jax.Array, stride: int) -> jax.Array:
    return lax.conv_general_dilated(x, kernel, (stride, stride), "VALID",
                                    dimension_numbers=_DIMS)


@functools.partial(jax.custom_vjp, nondiff_argnums=(2,))
def _conv_fast_kernel_grad(x: jax.Array, kernel: jax.Array, stride: int) -> jax.Array:
    return _forward(x, kernel, stride)


def _conv_fwd(x, kernel, stride):
    return _forward(x, kernel, stride), (x, kernel)


def _conv_bwd(stride, residuals, g):
    x, kernel = residuals
    kh, kw = kernel.shape[:2]

    def add_image(total, image_and_grad):
        image, image_g = image_and_grad
        return total + _patches(image, kh, kw, stride).T @ image_g.reshape(-1, g.shape[3]), None

    d_kernel, _ = lax.scan(add_image, jnp.zeros((kh * kw * x.shape[3], g.shape[3]), g.dtype),
                           (x, g))
    # The input's gradient: g spread back over the input, a full convolution of g (its
    # rows and columns spaced by the stride) with the flipped, transposed kernel. Low
    # side padded by k - 1, high side by k - 1 plus the rows the stride left unread.
    if stride > 1:
        g = lax.pad(g, jnp.zeros((), g.dtype),
                    ((0, 0, 0), (0, 0, stride - 1), (0, 0, stride - 1), (0, 0, 0)))
    g = jnp.pad(g, ((0, 0), (kh - 1, x.shape[1] - g.shape[1]),
                    (kw - 1, x.shape[2] - g.shape[2]), (0, 0)))
    flipped = jnp.transpose(kernel[::-1, ::-1], (0, 1, 3, 2))
    return _forward(g, flipped, 1), d_kernel.reshape(kernel.shape)


_conv_fast_kernel_grad.defvjp(_conv_fwd, _conv_bwd)
