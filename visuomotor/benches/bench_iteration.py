"""Time of one controller-learning iteration on the 7-DoF arm task, split by stage.

    uv run python visuomotor/benches/bench_iteration.py [--iterations 8]

arm7_peg: 4 conditions, 5 samples per condition, T = 100, dX = 26, dU = 7, with the
default experiment settings. Runs the training loop itself
(`TrajectoryOptimization.iterate`), which times each stage: sampling (MuJoCo), cost
expansion, GMM prior update (EM), dynamics fit, trajectory optimisation (step size and
eta search). The first iteration compiles. Goal: everything but sampling under 0.1 s per
condition on 2 cores after compilation.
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--samples", type=int, default=5)
    args = parser.parse_args()

    task = envs.make("arm7_peg")
    config = from_dict({"name": "bench", "task": "arm7_peg",
                        "algorithm": {"samples_per_condition": args.samples}})
    algorithm = TrajectoryOptimization(config, task)
    state = algorithm.initial_state()
    stages = algorithm.STAGES
    per_iteration, fresh_em = [], []
    for _ in range(args.iterations):
        clusters = [cs.prior.num_clusters for cs in state.conditions]
        per_iteration.append(algorithm.iterate(state)["seconds"])
        # the mixture starts afresh while the buffer fills and K grows, then warm-starts
        fresh_em.append(clusters != [cs.prior.num_clusters for cs in state.conditions])

    n = task.num_conditions
    print(f"arm7_peg iteration ({n} conditions, {args.samples} samples, T={task.T}, "
          f"dX={task.dX}, dU={task.dU}); {platform.machine()}, {os.cpu_count()} cores, "
          f"JAX {jax.__version__} on {jax.devices()[0].platform}, {time.strftime('%Y-%m-%d')}")
    print("| iteration | EM | " + " | ".join(stages) + " | all but sampling, per condition |")
    print("| ---: | --- |" + " ---: |" * (len(stages) + 1))

    def rest(times):
        return sum(times[s] for s in stages if s != "sampling") / n

    # Iteration 0 compiles everything but the step-size estimate, which first runs (and
    # compiles) in iteration 1; the mixture starts afresh while the buffer fills and K grows.
    notes = {0: " (compiles)", 1: " (compiles the step-size rule)"}
    for i, (times, fresh) in enumerate(zip(per_iteration, fresh_em, strict=True)):
        print(f"| {i}{notes.get(i, '')} | {'fresh' if fresh else 'warm'} | "
              + " | ".join(f"{times[s]:.3f} s" for s in stages) + f" | {rest(times):.3f} s |")
    steady = [rest(t) for t in per_iteration[2:]]
    if steady:
        print(f"from iteration 2 on (all compiled): everything but sampling takes "
              f"{np.mean(steady):.3f} s per condition (median {np.median(steady):.3f} s, "
              f"max {np.max(steady):.3f} s; goal < 0.1 s); sampling "
              f"{np.mean([t['sampling'] for t in per_iteration[2:]]) / n:.3f} s")


if __name__ == "__main__":
    main()
