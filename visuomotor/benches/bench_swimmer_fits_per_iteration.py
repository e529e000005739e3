"""Guided policy search on the swimmer, its fitted dynamics against MuJoCo's at every
iteration.

GPS with the GMM prior (5 samples per iteration, KL step 1.0 floored at 0.3x, as the
swimmer comparison) from a holding controller of the given stiffness. After each
iteration, the dynamics it fitted on the first start are compared with MuJoCo's own
linearisation around the same samples' mean: the median over steps of the relative
error of the state part A and the torque part B of [A B], and the mean |d v_x / d u|
of each (how strongly the torques push the head forward).

    uv run python visuomotor/benches/bench_swimmer_fits_per_iteration.py [--stiffness 1000]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from visuomotor import envs
from visuomotor.algorithms import TrajectoryOptimization
from visuomotor.config import from_dict
from visuomotor.envs.linearization import true_dynamics

VX = 5  # the head's forward speed in the state


def relative_error(fitted: np.ndarray, true: np.ndarray) -> float:
    """Median over steps of |fitted - true| / |true| (Frobenius)."""
    return float(np.median(np.linalg.norm(fitted - true, axis=(1, 2))
                           / np.linalg.norm(true, axis=(1, 2))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stiffness", type=float, default=1000.0)
    parser.add_argument("--iterations", type=int, default=12)
    parser.add_argument("--fluid", default="mujoco", choices=("mujoco", "resistive"))
    args = parser.parse_args()
    config = from_dict({
        "name": "fits", "task": "swimmer", "task_options": {"fluid": args.fluid},
        "algorithm": {"samples_per_condition": 5, "kl_step": 1.0, "min_step_mult": 0.3},
        "dynamics": {"prior": "gmm"},
        "initial_controller": {"initial_variance": 400.0, "final_weight": 1.0,
                               "hold_torque": False, "stiffness": args.stiffness}})
    task = envs.make("swimmer", fluid=args.fluid)
    algorithm = TrajectoryOptimization(config, task)
    state = algorithm.initial_state()
    samples = {}
    sample = algorithm.sampler.sample

    def keeping(c, controller, n, key, noise_sigma):
        batch = sample(c, controller, n, key, noise_sigma)
        samples[c] = (np.asarray(batch.x), np.asarray(batch.u))
        return batch

    algorithm.sampler.sample = keeping
    dX = task.dX
    print(f"fluid {args.fluid}, holding stiffness {args.stiffness:g}, first start")
    print("| iteration | left of the 2 m | A rel. error | B rel. error |"
          " d v_x / d u fitted | MuJoCo |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: |")
    for _ in range(args.iterations):
        metrics = algorithm.iterate(state)
        x, u = samples[0]
        fitted = np.asarray(state.conditions[0].last[1].F)[:-1]
        true = np.asarray(true_dynamics(task, 0, x.mean(0), u.mean(0),
                                        agent=algorithm.agent).F)[:-1]
        print(f"| {metrics['iteration']} | {metrics['distance'][0]:.2f} |"
              f" {relative_error(fitted[:, :, :dX], true[:, :, :dX]):.2f} |"
              f" {relative_error(fitted[:, :, dX:], true[:, :, dX:]):.2f} |"
              f" {np.abs(fitted[:, VX, dX:]).mean():.4f} | {np.abs(true[:, VX, dX:]).mean():.4f} |",
              flush=True)
    algorithm.close()


if __name__ == "__main__":
    main()
