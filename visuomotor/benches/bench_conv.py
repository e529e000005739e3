"""The vision trunk's gradient: XLA's convolutions with autodiff against policy/conv.py
(the kernel gradient as patch products), side by side in one run on this CPU.

    uv run python visuomotor/benches/bench_conv.py [--sizes 64 240] [--batch 25]

For each image size: the seconds of one jitted gradient of a pose regressor's loss over a
batch (the pose pretraining step without Adam), each way, and their ratio; the two
gradients agree to float32 rounding (printed). Single-threaded XLA, as the runs.
"""

from __future__ import annotations

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                                   "intra_op_parallelism_threads=1")

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from visuomotor.policy import vision


def _gradient_fn(size: int):
    model = vision.PoseRegressor(size, 9, rngs=nnx.Rngs(0))
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)

    def loss(params, images, targets):
        return jnp.mean((nnx.merge(graphdef, params, rest)(images) - targets) ** 2)

    return jax.jit(jax.grad(loss)), params


def _seconds(fn, *args, repeats: int) -> tuple[float, object]:
    out = jax.block_until_ready(fn(*args))  # compile
    start = time.perf_counter()
    for _ in range(repeats):
        out = jax.block_until_ready(fn(*args))
    return (time.perf_counter() - start) / repeats, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 240])
    parser.add_argument("--batch", type=int, default=25)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'size':>5} {'XLA autodiff (s)':>17} {'conv.py (s)':>12} {'ratio':>6} "
          f"{'max rel. diff':>14}")
    for size in args.sizes:
        images = jnp.asarray(rng.integers(0, 256, (args.batch, size, size, 3)), jnp.float32)
        targets = jnp.asarray(rng.normal(size=(args.batch, 9)), jnp.float32)
        repeats = 10 if size <= 100 else 3
        vision.KERNEL_GRADIENT = "patches"
        ours_fn, params = _gradient_fn(size)
        ours, ours_grad = _seconds(ours_fn, params, images, targets, repeats=repeats)
        vision.KERNEL_GRADIENT = "xla"
        try:
            xla_fn, _ = _gradient_fn(size)
            xla, xla_grad = _seconds(xla_fn, params, images, targets, repeats=repeats)
        finally:
            vision.KERNEL_GRADIENT = "patches"
        diffs = [float(jnp.max(jnp.abs(a - b)) / (jnp.max(jnp.abs(b)) + 1e-30))
                 for a, b in zip(jax.tree.leaves(ours_grad), jax.tree.leaves(xla_grad),
                                 strict=True)]
        print(f"{size:>5} {xla:>17.3f} {ours:>12.3f} {xla / ours:>5.2f}x {max(diffs):>14.1e}",
              flush=True)


if __name__ == "__main__":
    main()
