"""Diagnosis: can the walker network walk when it imitates the stabilised demonstration
directly, with more data and a bigger network than a GPS iteration gives it?

Makes the demonstration (as `[initial_controller] demonstration = true`), draws N noisy
rollouts of it, fits a network to its (clipped) actions at their states by plain
regression, and rolls the network out alone on the training and held-out starts.

    MUJOCO_GL=egl uv run python visuomotor/benches/diag_walker_imitation.py \\
        --variance 0.1 --samples 100 --hidden 256 256 --steps 30000 --batch 256
"""

from __future__ import annotations

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.algorithms.demonstrations import DemonstrationSettings, demonstration
from visuomotor.controllers import LinearGaussianController
from visuomotor.envs import make_agent
from visuomotor.envs.walker import walker
from visuomotor.gps import PolicyInputs, network_alone
from visuomotor.policy import GaussianPolicy, TrainingSettings, fit
from visuomotor.sampling import sample


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--variance", type=float, default=0.1, help="torque noise variance")
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--hidden", type=int, nargs="+", default=[64, 64])
    parser.add_argument("--steps", type=int, default=10000)
    parser.add_argument("--batch", type=int, default=25)
    parser.add_argument("--track-position", type=float, default=100.0,
                        help="the stabilising LQR's weight on joint positions (default 100)")
    args = parser.parse_args()

    task = walker()
    agent = make_agent(task)
    start = time.perf_counter()
    settings = DemonstrationSettings(stages=3, iterations=30,
                                     track_position=args.track_position)
    demo, _ = demonstration(task, 0, settings, agent=agent)
    K, k = np.asarray(demo.K), np.asarray(demo.k)
    T, dU = k.shape
    print(f"demonstration: {time.perf_counter() - start:.0f} s, |K| max {np.abs(K).max():.0f}")
    noisy = LinearGaussianController.from_covariance(
        demo.K, demo.k, jnp.broadcast_to(args.variance * jnp.eye(dU), (T, dU, dU)))
    batch = sample(agent, 0, noisy, args.samples, jax.random.PRNGKey(0))
    fell = int(np.sum(batch.x[:, -1, 1] < task.fall_height))
    print(f"{args.samples} samples at torque variance {args.variance}: {fell} fell, mean "
          f"travelled {np.mean(batch.x[:, -1, 0]):.2f} m")

    x = batch.x.reshape(-1, task.dX)
    low, high = agent.u_min, agent.u_max  # what the simulator would apply
    raw = np.einsum("tux,ntx->ntu", K, batch.x) + k[None]
    print(f"controller actions at the samples: |u| up to {np.abs(raw).max():.0f} N m, "
          f"{np.mean((raw < low) | (raw > high)):.1%} beyond the motors' range (clipped)")
    targets = np.clip(raw, low, high)
    policy = GaussianPolicy.mlp(task.dX, dU, tuple(args.hidden), activation="relu")
    losses = fit(policy, jnp.asarray(x), jnp.asarray(targets.reshape(-1, dU)),
                 jnp.broadcast_to(jnp.eye(dU), (len(x), dU, dU)),
                 TrainingSettings(steps=args.steps, batch_size=args.batch))
    print(f"network {args.hidden}: loss {losses[:50].mean():.3g} -> {losses[-200:].mean():.3g}")
    test = task.test_split()
    for name, split in (("training start", task), ("held-out starts", test)):
        split_agent = make_agent(split)
        outcomes = []
        for c in range(split.num_conditions):
            obs = network_alone(policy, split_agent, c, PolicyInputs(), split)
            state = "fell" if split.fallen(obs) else "up"
            outcomes.append(f"{split.travelled(obs):+.2f} m ({state})")
        print(f"network alone, {name}: " + ", ".join(outcomes))


if __name__ == "__main__":
    main()
