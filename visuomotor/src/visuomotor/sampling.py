"""Rollouts of a linear-Gaussian controller on any `Agent`.

Controllers are applied in numpy: a rollout is a sequential loop of small matrix-vector
products, where dispatching JAX operations one by one would cost more than the math.
"""

from __future__ import annotations

from dataclasses import dataclass

import jax
import numpy as np

from visuomotor.controllers import LinearGaussianController, smooth_noise


@dataclass(frozen=True)
class SampleBatch:
    """N trajectories of one condition. Shapes: x (N, T, dX), u (N, T, dU),
    ee (N, T, dE) end-effector points, ee_jac (N, T, dE, dX), noise (N, T, dU)."""

    x: np.ndarray
    u: np.ndarray
    ee: np.ndarray
    ee_jac: np.ndarray
    noise: np.ndarray

    @property
    def num_samples(self) -> int:
        return self.x.shape[0]

    @staticmethod
    def concatenate(batches: list[SampleBatch]) -> SampleBatch:
        return SampleBatch(*(np.concatenate([getattr(b, f) for b in batches])
                             for f in ("x", "u", "ee", "ee_jac", "noise")))


def rollout(agent, condition: int, controller: LinearGaussianController,
            noise: np.ndarray) -> SampleBatch:
    """One trajectory: reset to `condition`, then T steps of u_t = K_t x_t + k_t + chol_t noise_t.

    `agent` implements `visuomotor.envs.Agent`. Returns a batch of one.
    """
    K, k, chol = (np.asarray(a) for a in (controller.K, controller.k, controller.chol))
    T = K.shape[0]
    obs = agent.reset(condition)
    xs, us, ees, jacs = [], [], [], []
    for t in range(T):
        u = K[t] @ obs.x + k[t] + chol[t] @ noise[t]
        xs.append(obs.x)
        ees.append(obs.ee)
        jacs.append(obs.ee_jac)
        us.append(u)
        if t < T - 1:
            obs = agent.step(u)
    return SampleBatch(np.stack(xs)[None], np.stack(us)[None], np.stack(ees)[None],
                       np.stack(jacs)[None], np.asarray(noise)[None])


def sample(agent, condition: int, controller: LinearGaussianController, n: int,
           key: jax.Array, noise_sigma: float = 2.0, noisy: bool = True) -> SampleBatch:
    """`n` rollouts with smoothed exploration noise drawn from `key` (zero noise if not `noisy`)."""
    T, dU = controller.horizon, controller.action_dim
    batches = []
    for sample_key in jax.random.split(key, n):
        noise = (np.asarray(smooth_noise(sample_key, T, dU, noise_sigma)) if noisy
                 else np.zeros((T, dU)))
        batches.append(rollout(agent, condition, controller, noise))
    return SampleBatch.concatenate(batches)
