"""Diagnosis: can the cube's full-state network insert the block when it imitates a run's
controllers directly, with more samples and training than a GPS iteration gives it?

Loads the controllers a run saved (e.g. the controller phase's, whose means insert the
block at all nine positions), draws N noisy rollouts of each, fits a full-state network
to the controllers' mean actions at those states (weighted by their precisions, as the
policy step does, or unweighted), and rolls the network out alone on the training and
the new positions. A network that still misses here has a representation or
generalisation problem; one that inserts points at the GPS loop instead. `--dagger`
adds the network's own states, labelled by the controllers, and refits; `--trace`
prints the block's path under the controller and under the network.

    MUJOCO_GL=egl uv run python visuomotor/benches/diag_cube_imitation.py \\
        runs/cube_pipeline/cube_controllers --samples 10 --noise-scale 0.5 --trace 7

(docs/benchmarks.md, issue 28, finding 3: on the square-edged hole of beaa81f and
before, the network landed 2-3 cm off and stayed on the rim whatever the data.)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.controllers import LinearGaussianController
from visuomotor.envs import make, make_agent, rollout
from visuomotor.gps import (
    PolicyInputs,
    controller_pairs,
    network_alone,
    network_evaluation,
    network_rollout,
)
from visuomotor.policy import GaussianPolicy, TrainingSettings, fit
from visuomotor.sampling import SampleBatch, sample
from visuomotor.sampling.serial import controller_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run folder with controllers/condition_*.npz")
    parser.add_argument("--task", default="arm7_cube")
    parser.add_argument("--samples", type=int, default=5, help="rollouts per condition")
    parser.add_argument("--noise-scale", type=float, default=1.0,
                        help="scale of the controllers' own noise in the rollouts")
    parser.add_argument("--hidden", type=int, nargs="+", default=[40, 40])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--batch", type=int, default=25)
    parser.add_argument("--weight-decay", type=float, default=0.005)
    parser.add_argument("--unweighted", action="store_true",
                        help="identity weights instead of the controllers' precisions")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dagger", type=int, default=0, metavar="ROUNDS",
                        help="add the network's own rollouts, labelled by the controllers, "
                             "and refit, this many times (DAgger)")
    parser.add_argument("--trace", type=int, nargs="*", default=[],
                        help="conditions whose block tip to print over time, the controller's "
                             "mean rollout beside the network's")
    args = parser.parse_args()

    task = make(args.task)
    agent = make_agent(task)
    inputs = PolicyInputs(config_dim=2 * task.nq, target_points=3 * task.num_points)
    controllers = [LinearGaussianController.load(args.run / "controllers" /
                                                 f"condition_{c}.npz")
                   for c in range(task.num_conditions)]
    start = time.perf_counter()
    states, observations = [], []
    for c, controller in enumerate(controllers):
        noisy = LinearGaussianController.from_covariance(
            controller.K, controller.k, controller.cov * args.noise_scale ** 2)
        batch = sample(agent, c, noisy, args.samples, jax.random.PRNGKey(args.seed * 100 + c))
        bottom = task.hole_bottom(c)
        inserted = int(np.sum(np.linalg.norm(batch.ee[:, -1, :3] - bottom, axis=-1)
                              < task.success_threshold))
        states.append(batch.x)
        observations.append(inputs.of_condition(batch, task, c))
        print(f"condition {c}: {inserted}/{args.samples} noisy rollouts inserted")
    print(f"sampling: {time.perf_counter() - start:.0f} s")
    policy = fit_network(args, task, controllers, states, observations)
    for round_ in range(args.dagger):  # DAgger: the network's own states, labelled
        d = network_evaluation(policy, inputs, task, agent)["policy_distance"]
        print(f"round {round_}: network alone inserts at "
              f"{int(np.sum(np.asarray(d) < task.success_threshold))}/9")
        for c in range(task.num_conditions):
            out = SampleBatch.from_rollouts([network_rollout(
                policy, agent, c, inputs, inputs.true_target_of(task, c))])
            states[c] = np.concatenate([states[c], out.x])
            observations[c] = np.concatenate(
                [observations[c], inputs.of_condition(out, task, c)])
        policy = fit_network(args, task, controllers, states, observations)
    test_task = task.test_split()
    metrics = network_evaluation(policy, inputs, task, agent, test_task, make_agent(test_task))
    for c in range(task.num_conditions):  # where the misses stop: on the rim or far off
        obs = network_alone(policy, agent, c, inputs, task)
        offset = np.asarray(obs.ee[:3]) - task.hole_bottom(c)
        print(f"condition {c}: block tip - hole bottom = ({offset[0]:+.3f}, "
              f"{offset[1]:+.3f}, {offset[2]:+.3f}) m")
    for c in args.trace:
        trace(task, agent, controllers[c], policy, inputs, c)
    for name, key, n in (("training", "policy_distance", None),
                         ("new", "policy_test_distance", 4)):
        d = np.asarray(metrics[key][:n])
        print(f"network alone, {name} positions: {int(np.sum(d < task.success_threshold))}/"
              f"{len(d)} inserted; distances " + " ".join(f"{v:.3f}" for v in d))


def fit_network(args, task, controllers, states, observations) -> GaussianPolicy:
    """A fresh network fitted to the controllers' mean actions at `states`."""
    obs, targets, weights = controller_pairs(controllers, states, observations)
    if args.unweighted:
        weights = jnp.broadcast_to(jnp.eye(task.dU), weights.shape)
    policy = GaussianPolicy.mlp(task.dX, task.dU, tuple(args.hidden), activation="relu",
                                seed=args.seed)
    start = time.perf_counter()
    losses = fit(policy, obs, targets, weights,
                 TrainingSettings(steps=args.steps, batch_size=args.batch,
                                  weight_decay=args.weight_decay, seed=args.seed))
    print(f"network {args.hidden}, {len(obs)} pairs: loss {losses[:50].mean():.3g} -> "
          f"{losses[-200:].mean():.3g} ({time.perf_counter() - start:.0f} s)")
    return policy


def trace(task, agent, controller, policy, inputs, c) -> None:
    """Condition c's block tip relative to the hole bottom every 10 steps, under the
    controller's mean and under the network, and the network's action error against
    the controller's mean action at the network's own states."""
    mean = rollout(agent, controller_policy(controller, np.zeros(controller.k.shape)), c)
    net = network_rollout(policy, agent, c, inputs, inputs.true_target_of(task, c))
    bottom = task.hole_bottom(c)
    K, k = np.asarray(controller.K), np.asarray(controller.k)
    print(f"condition {c}:   t  controller mean tip (cm)   network tip (cm)   "
          f"|u_net - u_controller| at the network's states")
    for t in range(0, task.horizon, 10):
        a, b = (mean.EE[t, :3] - bottom) * 100, (net.EE[t, :3] - bottom) * 100
        error = np.linalg.norm(net.U[t] - (K[t] @ net.X[t] + k[t]))
        print(f"  {t:3d}  ({a[0]:+5.1f} {a[1]:+5.1f} {a[2]:+5.1f})  "
              f"({b[0]:+5.1f} {b[1]:+5.1f} {b[2]:+5.1f})  {error:6.2f}")


if __name__ == "__main__":
    main()
