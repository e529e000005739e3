"""Sampling linear-Gaussian controllers on any `Agent` (see `visuomotor.envs.rollout`).

Controllers are applied in numpy: a rollout is a sequential loop of small matrix-vector
products, where dispatching JAX operations one at a time would cost more than the math.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from visuomotor.controllers import LinearGaussianController, smooth_noise
from visuomotor.envs import Agent, Rollout, rollout


@dataclass(frozen=True)
class SampleBatch:
    """N trajectories of one condition. Shapes: x (N, T, dX), u (N, T, dU), ee (N, T, dE)
    end-effector points, ee_jac (N, T, dE, dX)."""

    x: np.ndarray
    u: np.ndarray
    ee: np.ndarray
    ee_jac: np.ndarray

    @property
    def num_samples(self) -> int:
        return self.x.shape[0]

    @classmethod
    def from_rollouts(cls, rollouts: list[Rollout]) -> SampleBatch:
        return cls(*(np.stack([getattr(r, f) for r in rollouts])
                     for f in ("X", "U", "EE", "EE_JAC")))


def controller_policy(controller: LinearGaussianController, noise: np.ndarray):
    """`policy(t, obs)` applying u_t = K_t x_t + k_t + chol_t noise_t (noise (T, dU))."""
    K, k, chol = (np.asarray(a) for a in (controller.K, controller.k, controller.chol))
    return lambda t, obs: K[t] @ obs.x + k[t] + chol[t] @ noise[t]


def sample(agent: Agent, condition: int, controller: LinearGaussianController, n: int,
           key: jax.Array, noise_sigma: float = 2.0, noisy: bool = True) -> SampleBatch:
    """`n` rollouts of `controller` with smoothed exploration noise drawn from `key`
    (zero noise if not `noisy`)."""
    T, dU = controller.horizon, controller.action_dim
    rollouts = []
    for sample_key in jax.random.split(key, n):
        noise = (np.asarray(smooth_noise(sample_key, T, dU, noise_sigma)) if noisy
                 else np.zeros((T, dU)))
        rollouts.append(rollout(agent, controller_policy(controller, noise), condition))
    return SampleBatch.from_rollouts(rollouts)
