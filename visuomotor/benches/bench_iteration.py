"""Time of one controller-learning iteration on the 7-DoF arm task, split by stage.

    uv run python visuomotor/benches/bench_iteration.py [--iterations 8]

arm7_peg: 4 conditions, 5 samples per condition, T = 100, dX = 26, dU = 7. Each stage
is timed separately (after the first iteration, which compiles): sampling (MuJoCo),
cost expansion, GMM prior update (EM), dynamics fit, trajectory optimisation (eta search).
Goal: everything but sampling under 0.1 s per condition on 2 cores after compilation.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor import envs, trajopt
from visuomotor.algorithms.trajectory_only import (
    TrajectoryOptimization,
    _mean_expansion,
    task_cost,
)
from visuomotor.config import from_dict
from visuomotor.dynamics import fit_dynamics, fit_initial_state
from visuomotor.sampling import sample

STAGES = ("sampling", "cost", "gmm", "dynamics", "trajopt")


def _block(tree):
    jax.tree_util.tree_map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready")
                           else a, tree)
    return tree


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--samples", type=int, default=5)
    args = parser.parse_args()

    task = envs.make("arm7_peg")
    agent = task.make_agent()
    costs = [task_cost(task, c) for c in range(task.num_conditions)]
    start = TrajectoryOptimization(from_dict({"name": "bench", "task": "arm7_peg"}), task)
    conditions = start.initial_state().conditions  # controllers and priors as in training
    controllers = [cs.controller for cs in conditions]
    priors = [cs.prior for cs in conditions]
    etas = [1.0] * task.num_conditions
    key = jax.random.PRNGKey(0)
    per_iteration, warm_em = [], []
    for _ in range(args.iterations):
        times = dict.fromkeys(STAGES, 0.0)
        warm = True
        for c in range(task.num_conditions):
            key, sub = jax.random.split(key)
            t = time.perf_counter()
            batch = sample(agent, c, controllers[c], args.samples, sub)
            times["sampling"] += time.perf_counter() - t
            x, u = jnp.asarray(batch.x), jnp.asarray(batch.u)
            t = time.perf_counter()
            cost = _block(_mean_expansion(costs[c], x, u, jnp.asarray(batch.ee),
                                          jnp.asarray(batch.ee_jac)))
            times["cost"] += time.perf_counter() - t
            t = time.perf_counter()
            clusters = priors[c].num_clusters
            _block(priors[c].update(x, u))
            times["gmm"] += time.perf_counter() - t
            warm &= priors[c].num_clusters == clusters  # else EM started afresh
            t = time.perf_counter()
            dynamics = _block(fit_dynamics(x, u, priors[c]))
            initial = _block(fit_initial_state(x[:, 0], diagonal=True))
            times["dynamics"] += time.perf_counter() - t
            t = time.perf_counter()
            result = _block(trajopt.optimize(cost, dynamics, initial, controllers[c],
                                             1.0 * task.T, etas[c]))
            times["trajopt"] += time.perf_counter() - t
            controllers[c], etas[c] = result.controller, float(result.eta)
        per_iteration.append(times)
        warm_em.append(warm)

    n = task.num_conditions
    print(f"arm7_peg iteration ({n} conditions, {args.samples} samples, T={task.T}, "
          f"dX={task.dX}, dU={task.dU}); {platform.machine()}, {os.cpu_count()} cores, "
          f"JAX {jax.__version__} on {jax.devices()[0].platform}, {time.strftime('%Y-%m-%d')}")
    print("| iteration | EM | " + " | ".join(STAGES) + " | all but sampling, per condition |")
    print("| ---: | --- |" + " ---: |" * (len(STAGES) + 1))

    def rest(times):
        return sum(v for k, v in times.items() if k != "sampling") / n

    for i, (times, warm) in enumerate(zip(per_iteration, warm_em, strict=True)):
        label = f"{i} (compiles)" if i == 0 else str(i)
        print(f"| {label} | {'warm' if warm else 'fresh'} | "
              + " | ".join(f"{times[s]:.3f} s" for s in STAGES) + f" | {rest(times):.3f} s |")
    # The mixture starts afresh while the sample buffer fills and K grows (the first two
    # iterations here); from then on every update is warm-started.
    steady = [t for t, w in zip(per_iteration[1:], warm_em[1:], strict=True) if w]
    compiled = per_iteration[1:] or per_iteration
    print(f"after compilation, all iterations: {np.mean([rest(t) for t in compiled]):.3f} s "
          f"per condition for everything but sampling (goal < 0.1 s)")
    if steady:
        print(f"after compilation, warm-started EM ({len(steady)} iterations): "
              f"{np.mean([rest(t) for t in steady]):.3f} s per condition")


if __name__ == "__main__":
    main()
