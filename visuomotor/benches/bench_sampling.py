"""Sampling serial vs on Ray actors, side by side, and the network policy's training step.

    uv run python visuomotor/benches/bench_sampling.py [--samples 20] [--workers 2]

On arm7_peg (4 conditions, T = 100, dX = 26, dU = 7): `--samples` rollouts per condition
of the initial controllers, serially in this process and on `--workers` Ray actors (Ray
start-up not counted: it happens once per run), best of 3; checks that both give the
same samples. Then one policy step: 3000 Adam steps (batches of 25) of the 2x40 ReLU
network on all the pairs of those samples (after a first, compiling fit).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import jax
import numpy as np

from visuomotor import envs
from visuomotor.algorithms.trajectory_only import TrajectoryOptimization
from visuomotor.config import from_dict
from visuomotor.policy import GaussianPolicy, TrainingSettings, fit, weighted_loss
from visuomotor.sampling import RaySampler, SerialSampler


def _time_sampling(sampler, controllers, samples: int, key) -> tuple[float, list]:
    best, batches = float("inf"), []
    for _ in range(3):
        start = time.perf_counter()
        batches = [sampler.sample(c, ctrl, samples, jax.random.fold_in(key, c))
                   for c, ctrl in enumerate(controllers)]
        best = min(best, time.perf_counter() - start)
    return best, batches


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    task = envs.make("arm7_peg")
    algorithm = TrajectoryOptimization(from_dict({"name": "bench", "task": "arm7_peg"}), task)
    controllers = [cs.controller for cs in algorithm.initial_state().conditions]
    key = jax.random.PRNGKey(0)
    serial, serial_batches = _time_sampling(SerialSampler(envs.make_agent(task)), controllers,
                                            args.samples, key)
    start = time.perf_counter()
    with RaySampler(task, args.workers) as ray_sampler:
        startup = time.perf_counter() - start
        parallel, ray_batches = _time_sampling(ray_sampler, controllers, args.samples, key)
    same = all(np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
               for a, b in zip(serial_batches, ray_batches, strict=True))

    n = task.num_conditions
    print(f"arm7_peg sampling ({n} conditions x {args.samples} rollouts, T={task.T}); "
          f"{platform.machine()}, {os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}")
    print(f"| | serial | Ray, {args.workers} workers | ratio |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| sampling, one iteration | {serial:.2f} s | {parallel:.2f} s | "
          f"{serial / parallel:.2f}x faster |")
    print(f"same samples: {same}; Ray start-up and actors: {startup:.1f} s (once per run)")

    x = np.concatenate([b.x for b in serial_batches]).reshape(-1, task.dX)
    u = np.concatenate([b.u for b in serial_batches]).reshape(-1, task.dU)
    precision = np.broadcast_to(np.eye(task.dU), (len(u), task.dU, task.dU))
    policy = GaussianPolicy.mlp(task.dX, task.dU, (40, 40))
    fit(policy, x, u, precision, TrainingSettings(steps=3000, seed=1))  # compiles
    before = float(weighted_loss(policy, x, u, precision))
    start = time.perf_counter()
    fit(policy, x, u, precision, TrainingSettings(steps=3000))
    seconds = time.perf_counter() - start
    print(f"policy step: 3000 Adam steps of the 2x40 network on {len(u)} pairs: "
          f"{seconds:.2f} s (loss on all pairs {before:.3g} -> "
          f"{float(weighted_loss(policy, x, u, precision)):.3g})")


if __name__ == "__main__":
    main()
