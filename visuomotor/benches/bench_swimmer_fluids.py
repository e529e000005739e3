"""The swimmer in MuJoCo's water and in the resistive fluid, side by side.

For each fluid: the drag on one straight link crossing and running along the fluid at
0.1 and 1 m/s; the time of one 20 s rollout; and how far iLQG with the true model
gets the body from rest in 30 iterations (every iteration run, starting from the
controller GPS starts from). A local method needs the fitted or true linear dynamics
around a still body to show thrust: in MuJoCo's quadratic water they hardly do.

    uv run python visuomotor/benches/bench_swimmer_fluids.py [--iterations 30]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from visuomotor import envs
from visuomotor.algorithms.ilqg import ilqg


def link_drag(agent, speed: float) -> tuple[float, float]:
    """(across, along): the drag on each link of the straight body moving sideways /
    lengthways at `speed` (N)."""
    links = 3
    agent.set_state(np.zeros(5), np.array([0.0, speed, 0.0, 0.0, 0.0]))
    across = -agent.data.qfrc_passive[1] / links
    agent.set_state(np.zeros(5), np.array([speed, 0.0, 0.0, 0.0, 0.0]))
    along = -agent.data.qfrc_passive[0] / links
    return float(across), float(along)


def rollout_seconds(agent, repeats: int = 3) -> float:
    """Seconds for one 20 s rollout of a travelling-wave stroke (the best of `repeats`)."""
    best = np.inf
    for _ in range(repeats):
        agent.reset(0)
        start = time.perf_counter()
        for k in range(agent.horizon):
            agent.step(100.0 * np.sin(2 * np.pi * k * agent.dt + np.array([0.0, -np.pi / 2])))
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=30)
    args = parser.parse_args()
    rows = []
    for fluid in ("mujoco", "resistive"):
        task = envs.make("swimmer", fluid=fluid)
        agent = task.make_agent()
        slow, fast = link_drag(agent, 0.1), link_drag(agent, 1.0)
        seconds = rollout_seconds(agent)
        result = ilqg(task, 0, iterations=args.iterations, agent=agent, tol=0.0)
        rows.append((fluid, slow, fast, seconds, result))
        print(f"{fluid}: iLQG distances {[round(d, 2) for d in result.distances]}", flush=True)
    print()
    print("| fluid | drag across / along at 0.1 m/s (N) | at 1 m/s (N) | rollout (s) |"
          f" iLQG from rest: left of the 2 m after {args.iterations} iterations | iLQG time (s) |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for fluid, slow, fast, seconds, result in rows:
        print(f"| {fluid} | {slow[0]:.2f} / {slow[1]:.2f} | {fast[0]:.1f} / {fast[1]:.1f} |"
              f" {seconds:.3f} | {result.distances[0]:.2f} -> {result.final_distance:.2f} |"
              f" {result.seconds:.0f} |")
    mujoco_row, resistive_row = rows
    print(f"\nrollout time, resistive / mujoco: {resistive_row[3] / mujoco_row[3]:.1f}x")


if __name__ == "__main__":
    main()
