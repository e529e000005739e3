"""The swimmer in MuJoCo's water and in the resistive fluid, side by side.

For each fluid: the drag on one straight link crossing and running along the fluid at
0.1 and 1 m/s; the time of one 20 s rollout; and how far iLQG with the true model
gets the body from rest in 30 iterations (every iteration run, starting from the
controller GPS starts from). A local method needs the fitted or true linear dynamics
around a still body to show thrust: in MuJoCo's quadratic water they hardly do. Last,
how often the first noisy samples (torque noise of sd 20 N m) throw the joints against
their limits, for holding controllers of several stiffnesses.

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


def joint_limit_fraction(fluid: str, stiffness: float, samples: int = 5) -> float:
    """Fraction of the steps of `samples` noisy rollouts of GPS's first controller
    (`stiffness`, torque noise of sd 20 N m) with a joint within 0.15 rad of its limit."""
    import jax

    from visuomotor.algorithms import TrajectoryOptimization
    from visuomotor.config import from_dict

    config = from_dict({"name": "limits", "task": "swimmer", "task_options": {"fluid": fluid},
                        "initial_controller": {"initial_variance": 400.0, "final_weight": 1.0,
                                               "hold_torque": False, "stiffness": stiffness}})
    algorithm = TrajectoryOptimization(config, envs.make("swimmer", fluid=fluid))
    controller = algorithm.initial_state().conditions[0].controller
    batch = algorithm.sampler.sample(0, controller, samples, jax.random.PRNGKey(1), 2.0)
    algorithm.close()
    limit = float(algorithm.agent.model.jnt_range[3, 1])
    joints = np.asarray(batch.x)[:, :, 3:5]
    return float(np.mean(np.abs(joints) > limit - 0.15))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=30)
    args = parser.parse_args()
    rows = []
    for fluid in ("mujoco", "resistive"):
        task = envs.make("swimmer", fluid=fluid)
        agent = envs.make_agent(task)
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
    print("\n| holding stiffness | steps at a joint limit, water | resistive |")
    print("| ---: | ---: | ---: |")
    for stiffness in (1.0, 10.0, 100.0, 1000.0):
        water, resistive = (joint_limit_fraction(f, stiffness) for f in ("mujoco", "resistive"))
        print(f"| {stiffness:g} | {100 * water:.0f} % | {100 * resistive:.0f} % |", flush=True)


if __name__ == "__main__":
    main()
