"""How well the swimmer's first fitted dynamics match MuJoCo's, for guided policy search.

From the body at rest, GPS's first controller (torque noise of sd 20 N m) is sampled:
20 rollouts to fit from, 20 more to test on. Fitted per-step dynamics (5 samples with
the GMM prior, 5 and 20 without) and MuJoCo's own linearisation around the fitting
samples' mean (`true_dynamics`, what `dynamics.source = "true_model"` uses) are
compared on the test rollouts' one-step predictions (rms per state block, against
"nothing changes") and on how strongly they say the torques move the head's forward
speed (mean |d v_x / d u|, which is what the LQR step follows toward the goal).

    uv run python visuomotor/benches/bench_swimmer_dynamics_fit.py [--fluid resistive]
        [--stiffness 1000]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor import envs
from visuomotor.algorithms import TrajectoryOptimization
from visuomotor.config import from_dict
from visuomotor.dynamics import fit_dynamics
from visuomotor.envs.linearization import true_dynamics

BLOCKS = {"positions": slice(0, 5), "head velocity": slice(5, 7), "joint velocities": slice(8, 10)}
VX = 5  # the head's forward speed in the state
REGULARISATION = 1e-6


def one_step_rms(F, f, x, u) -> np.ndarray:
    """rms over rollouts and steps of F [x_t; u_t] + f - x_{t+1}, per state entry."""
    xu = np.concatenate([x[:, :-1], u[:, :-1]], axis=2)
    predicted = np.einsum("tij,ntj->nti", F[:-1], xu) + f[None, :-1]
    return np.sqrt(((predicted - x[:, 1:]) ** 2).mean(axis=(0, 1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fluid", default="mujoco", choices=("mujoco", "resistive"))
    parser.add_argument("--stiffness", type=float, default=1.0,
                        help="the holding controller's stiffness (default 1, GPS's)")
    args = parser.parse_args()
    config = from_dict({"name": "fit", "task": "swimmer", "task_options": {"fluid": args.fluid},
                        "initial_controller": {"initial_variance": 400.0, "final_weight": 1.0,
                                               "hold_torque": False,
                                               "stiffness": args.stiffness}})
    task = envs.make("swimmer", fluid=args.fluid)
    algorithm = TrajectoryOptimization(config, task)
    state = algorithm.initial_state()
    condition = state.conditions[0]
    fit, test = (algorithm.sampler.sample(0, condition.controller, 20, jax.random.PRNGKey(s), 2.0)
                 for s in (1, 2))
    x, u = jnp.asarray(fit.x), jnp.asarray(fit.u)
    condition.prior.update(x[:5], u[:5])
    models = {
        "GMM prior, 5 samples": fit_dynamics(x[:5], u[:5], condition.prior, REGULARISATION),
        "no prior, 5 samples": fit_dynamics(x[:5], u[:5], None, REGULARISATION),
        "no prior, 20 samples": fit_dynamics(x, u, None, REGULARISATION),
        "MuJoCo, around the mean": true_dynamics(task, 0, np.asarray(x).mean(0),
                                                 np.asarray(u).mean(0), agent=algorithm.agent),
    }
    algorithm.close()
    xt, ut = np.asarray(test.x), np.asarray(test.u)
    still = np.sqrt(((xt[:, 1:] - xt[:, :-1]) ** 2).mean(axis=(0, 1)))
    print(f"fluid: {args.fluid}, holding stiffness {args.stiffness:g}; one-step rms error"
          " on 20 test rollouts")
    print("| dynamics | " + " | ".join(BLOCKS) + " | mean abs d v_x / d u |")
    print("| --- |" + " ---: |" * (len(BLOCKS) + 1))
    print("| nothing changes | " + " | ".join(f"{still[b].mean():.3f}" for b in BLOCKS.values())
          + " | — |")
    for name, model in models.items():
        F, f = np.asarray(model.F), np.asarray(model.f)
        rms = one_step_rms(F, f, xt, ut)
        sensitivity = np.abs(F[:-1, VX, task.dX:]).mean()
        print(f"| {name} | " + " | ".join(f"{rms[b].mean():.3f}" for b in BLOCKS.values())
              + f" | {sensitivity:.4f} |")


if __name__ == "__main__":
    main()
