"""Diagnosis: how stiff must the walker demonstration's feedback be?

Makes the walker demonstration's nominal gait once (iLQG by continuation on the task's
demonstration cost, as `[initial_controller] demonstration = true`), then stabilises it
with tracking LQR at several weights (`DemonstrationSettings.track_position`,
`track_action`) and, for each, prints the largest gain, how many of N noisy rollouts
(torque variance `--variance`, the learner's first exploration) fell, how far the rest
went, and how large the controller's actions got before the motors clipped them.

    MUJOCO_GL=egl uv run python visuomotor/benches/diag_walker_feedback.py \\
        --positions 100 10 --actions 0.1 1 10 --samples 10 --variance 1
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.algorithms.demonstrations import DemonstrationSettings, demonstration, stabilise
from visuomotor.controllers import LinearGaussianController
from visuomotor.envs import make_agent
from visuomotor.envs.walker import walker
from visuomotor.sampling import sample


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--positions", type=float, nargs="+", default=[100.0, 10.0],
                        help="track_position weights to try (default 100 10)")
    parser.add_argument("--actions", type=float, nargs="+", default=[0.1, 1.0, 10.0],
                        help="track_action weights to try (default 0.1 1 10)")
    parser.add_argument("--variance", type=float, default=1.0, help="torque noise variance")
    parser.add_argument("--samples", type=int, default=10)
    args = parser.parse_args()

    task = walker()
    agent = make_agent(task)
    start = time.perf_counter()
    settings = DemonstrationSettings(stages=3, iterations=30)
    _, results = demonstration(task, 0, settings, agent=agent)
    nominal = results[-1].trajectory
    print(f"demonstration: {time.perf_counter() - start:.0f} s; nominal walks "
          f"{nominal.x[-1, 0]:.2f} m, root height {nominal.x[:, 1].min():.2f}-"
          f"{nominal.x[:, 1].max():.2f} m")
    T, dU = task.T, task.dU
    print("| track_position | track_action | max gain (N m per unit) | fell | travelled "
          "(standing ones) | max raw action (N m) |")
    print("| ---: | ---: | ---: | ---: | --- | ---: |")
    for position in args.positions:
        for action in args.actions:
            tracked = dataclasses.replace(settings, track_position=position,
                                          track_action=action)
            demo = stabilise(task, 0, nominal.x, nominal.u, tracked, agent)
            noisy = LinearGaussianController.from_covariance(
                demo.K, demo.k, jnp.broadcast_to(args.variance * jnp.eye(dU), (T, dU, dU)))
            batch = sample(agent, 0, noisy, args.samples, jax.random.PRNGKey(0))
            fell = batch.x[:, :, 1].min(axis=1) < task.fall_height
            up = batch.x[~fell, -1, 0]
            raw = (np.einsum("tux,ntx->ntu", np.asarray(demo.K), batch.x)
                   + np.asarray(demo.k)[None])
            went = f"{up.mean():.2f} m ({up.min():.2f}-{up.max():.2f})" if len(up) else "-"
            print(f"| {position:g} | {action:g} | {np.abs(np.asarray(demo.K)).max():.0f} | "
                  f"{int(fell.sum())}/{args.samples} | {went} | {np.abs(raw).max():.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
