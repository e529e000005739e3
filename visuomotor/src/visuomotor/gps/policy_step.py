"""The policy step's training pairs: what the network is fitted to in guided policy search
(and when CEM and RWR start on a network, to imitate the initial controllers)."""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from visuomotor.controllers import LinearGaussianController


def controller_pairs(controllers: Sequence[LinearGaussianController], states: Sequence,
                     observations: Sequence) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(observations, target means, precisions), one row per sample and step over every
    condition: controller c's mean action K_t x + k_t at each of its samples' states
    `states[c]` (N, T, dX), seen by the network as `observations[c]` (N, T, dO), and its
    precision there (the weight of the step's squared error)."""
    obs, targets, precisions = [], [], []
    for controller, x, o in zip(controllers, states, observations, strict=True):
        K, k = np.asarray(controller.K), np.asarray(controller.k)
        x, o = np.asarray(x), np.asarray(o)
        obs.append(o.reshape(-1, o.shape[-1]))
        targets.append((np.einsum("tux,ntx->ntu", K, x) + k[None]).reshape(-1, k.shape[-1]))
        precision = np.asarray(controller.inv_cov)  # (T, dU, dU)
        precisions.append(np.broadcast_to(precision[None], (x.shape[0], *precision.shape))
                          .reshape(-1, *precision.shape[1:]))
    return tuple(jnp.asarray(np.concatenate(a)) for a in (obs, targets, precisions))
