"""Wall time of one guided-policy-search iteration, split by stage, with sampling serial
and on Ray side by side.

    uv run python visuomotor/benches/bench_gps_iteration.py [--task arm7_peg]
        [--method badmm] [--samples 5] [--iterations 8] [--workers 2]

Runs the training loop itself (`BADMMGPS.iterate` / `MDGPS.iterate`) twice on the same
config and seed: once sampling in this process, once on `--workers` Ray actors (Ray's
start-up not counted: it happens once per run). Both runs draw the same samples, so
every stage but sampling does the same work; the script checks that the metrics agree.
A first, unreported run compiles; the first two iterations of each run are left out of
the means all the same. Stages: sampling (MuJoCo rollouts), fitting (cost expansion, GMM
prior, dynamics), trajectory optimisation, policy (the network's supervised step, its
linearisation with the GMM prior and the dual step), evaluation (the network alone on
the training and held-out conditions).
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
from visuomotor.algorithms import make_algorithm
from visuomotor.config import from_dict

COMPILING = 2  # iterations left out of the means
GROUPS = {"sampling": ("sampling",), "fitting": ("cost", "gmm", "dynamics"),
          "trajectory optimisation": ("trajopt",), "policy": ("policy",),
          "evaluation": ("evaluation",)}


def _run(task_name: str, method: str, samples: int, iterations: int, workers: int):
    config = from_dict({"name": "bench", "task": task_name,
                        "algorithm": {"iterations": iterations,
                                      "samples_per_condition": samples},
                        "gps": {"method": method},
                        "sampling": {"workers": workers}})
    task = envs.make(task_name)
    start = time.perf_counter()
    algorithm = make_algorithm(config, task)
    startup = time.perf_counter() - start
    try:
        state = algorithm.initial_state()
        metrics = [algorithm.iterate(state) for _ in range(iterations)]
    finally:
        algorithm.close()
    return task, metrics, startup


def _mean_seconds(metrics, stages) -> float:
    return float(np.mean([sum(m["seconds"][s] for s in stages) for m in metrics[COMPILING:]]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--task", default="arm7_peg", choices=envs.names())
    parser.add_argument("--method", default="badmm", choices=("badmm", "mdgps"))
    parser.add_argument("--samples", type=int, default=5, help="per condition")
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    if args.iterations <= COMPILING:
        parser.error(f"--iterations must be more than {COMPILING} (those compile)")

    # A first, unreported run compiles everything, so neither measured run pays for
    # compilation the other one then reuses.
    _run(args.task, args.method, args.samples, COMPILING + 1, 0)
    task, serial, _ = _run(args.task, args.method, args.samples, args.iterations, 0)
    _, parallel, startup = _run(args.task, args.method, args.samples, args.iterations,
                                args.workers)
    same = all(a["distance"] == b["distance"] and a["policy_distance"] == b["policy_distance"]
               for a, b in zip(serial, parallel, strict=True))

    print(f"{args.task} {args.method} iteration ({task.num_conditions} conditions x "
          f"{args.samples} samples, T={task.T}, dX={task.dX}, dU={task.dU}); mean of "
          f"iterations {COMPILING}-{args.iterations - 1}; {platform.machine()}, "
          f"{os.cpu_count()} cores, JAX {jax.__version__} on {jax.devices()[0].platform}, "
          f"{time.strftime('%Y-%m-%d')}")
    print(f"| stage | serial sampling | Ray, {args.workers} workers | ratio |")
    print("| --- | ---: | ---: | ---: |")
    for label, stages in {**GROUPS, "total": ("total",)}.items():
        a, b = _mean_seconds(serial, stages), _mean_seconds(parallel, stages)
        ratio = f"{a / b:.2f}x" if label == "sampling" else ""
        print(f"| {label} | {a:.3f} s | {b:.3f} s | {ratio} |")
    print(f"same metrics: {same}; Ray start-up and actors: {startup:.1f} s (once per run)")


if __name__ == "__main__":
    main()
