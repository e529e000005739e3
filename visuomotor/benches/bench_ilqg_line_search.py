"""iLQG's line search started at 4x the last accepted step vs at 1, side by side.

    uv run python visuomotor/benches/bench_ilqg_line_search.py [--iterations 120] [--task swimmer]

The swimmer demonstration (`visuomotor.algorithms.demonstrations`: iLQG with the true model from a
holding controller, hold the start then swim at the target speed, then the tracking
feedback) on condition 0, once with each line search. Prints rollouts, seconds, the
final cost and the head's travel, and the ratios. On the swimmer every step is accepted
near the smallest step (2^-10), so a search that starts at 1 spends ~10 rollouts per
iteration on steps that fail.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

os.environ.setdefault("MUJOCO_GL", "egl")

from visuomotor import envs
from visuomotor.algorithms.demonstrations import DemonstrationSettings, demonstration


def demonstrate(task, iterations: int, warm: bool) -> dict:
    """The demonstration on condition 0 with one line search; its totals."""
    start = time.perf_counter()
    _, stages = demonstration(task, 0, DemonstrationSettings(stages=1, iterations=iterations),
                              warm_line_search=warm)
    x = stages[-1].trajectory.x
    return {"seconds": time.perf_counter() - start,
            "rollouts": sum(stage.rollouts for stage in stages),
            "cost": stages[-1].costs[-1], "travelled": float(x[-1, 0] - x[0, 0])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=120, help="iLQG iterations per stage")
    parser.add_argument("--task", default="swimmer", help="a task with a state cost")
    args = parser.parse_args()
    task = envs.make(args.task)
    print(f"{args.task}, condition 0, {args.iterations} iLQG iterations per stage; "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores")
    runs = {name: demonstrate(task, args.iterations, warm)
            for name, warm in (("start at 1", False), ("start at 4x last", True))}
    for name, r in runs.items():
        print(f"  {name:17s} {r['rollouts']:5d} rollouts  {r['seconds']:6.1f} s  "
              f"cost {r['cost']:.2f}  travelled {r['travelled']:.2f} m")
    cold, warm = runs["start at 1"], runs["start at 4x last"]
    print(f"  ratio (start at 1 / warm): rollouts {cold['rollouts'] / warm['rollouts']:.2f}x, "
          f"time {cold['seconds'] / warm['seconds']:.2f}x")


if __name__ == "__main__":
    main()
