"""CEM's and RWR's updates of a network policy (the paper ran both on the same networks
as guided policy search, as well as on linear-Gaussian controllers).

- CEM searches the network's parameters: a diagonal Gaussian over the flat parameter
  vector, refitted to the elite fraction of candidates by total cost, plus a constant
  extra spread so the search does not collapse (Szita & Lorincz 2006).
- RWR explores in action space, u = mu(o) + noise, and refits the network to its own
  noisy actions by regression weighted with the samples' RWR weights; the policy's
  covariance becomes the weighted covariance of the residuals, shrunk toward the previous
  one as the controllers' refit is (`weighted_fit.py`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx
from jax.flatten_util import ravel_pytree

from visuomotor.policy import GaussianPolicy, TrainingSettings, fit


def flat_parameters(policy: GaussianPolicy) -> tuple[np.ndarray, object]:
    """The network's trainable parameters as one vector (P,) and the function that
    turns such a vector back into the parameter tree."""
    flat, unravel = ravel_pytree(nnx.state(policy, nnx.Param))
    return np.asarray(flat, np.float64), unravel


def set_flat_parameters(policy: GaussianPolicy, flat: np.ndarray, unravel) -> None:
    nnx.update(policy, unravel(jnp.asarray(flat, jnp.float32)))


def elite_gaussian(candidates: np.ndarray, total_costs: np.ndarray, elite_fraction: float,
                   extra_std: float) -> tuple[np.ndarray, np.ndarray]:
    """CEM's refit: the mean and standard deviation (P,) of the cheapest
    round(elite_fraction * N) (at least 2) of the candidates (N, P), the deviation
    widened by `extra_std` in quadrature."""
    if not 0.0 < elite_fraction <= 1.0:
        raise ValueError(f"elite_fraction = {elite_fraction}: choose a value in (0, 1]")
    n = candidates.shape[0]
    n_elite = min(n, max(2, round(elite_fraction * n)))
    elite = candidates[np.argsort(total_costs, kind="stable")[:n_elite]]
    return elite.mean(axis=0), np.sqrt(elite.var(axis=0) + extra_std ** 2)


def weighted_regression(policy: GaussianPolicy, observations: np.ndarray,
                        actions: np.ndarray, weights: np.ndarray,
                        settings: TrainingSettings, ridge: float = 20.0,
                        min_variance: float = 1e-6) -> float:
    """RWR's refit on pairs (M, dO), (M, dU) with weights (M,) >= 0: the network's mean
    by weighted least squares in the metric of its current precision (`fit`, warm from
    its current parameters), then its covariance. Returns the effective sample size
    (sum w)^2 / sum w^2 the covariance was shrunk with."""
    w = np.asarray(weights, np.float64)
    if w.shape != (observations.shape[0],) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError("weights must be one non-negative number per pair, not all zero")
    w = w / w.sum()
    m = w.shape[0]
    # mean weight 1, so that the loss keeps the scale of an unweighted fit
    precisions = (m * w)[:, None, None] * np.asarray(policy.precision)[None]
    fit(policy, observations, actions, precisions, settings)
    residual = actions - np.asarray(_mean_in_chunks(policy, observations), np.float64)
    effective = 1.0 / np.sum(w * w)
    scatter = (residual * w[:, None]).T @ residual
    previous = np.asarray(policy.cov.get_value())
    cov = (effective * scatter + ridge * previous) / (effective + ridge)
    cov = 0.5 * (cov + cov.T) + min_variance * np.eye(cov.shape[0])
    policy.cov.set_value(jnp.asarray(cov))
    return float(effective)


def _mean_in_chunks(policy: GaussianPolicy, observations: np.ndarray, chunk: int = 4096):
    return np.concatenate([np.asarray(policy.mean(jnp.asarray(observations[i:i + chunk])))
                           for i in range(0, observations.shape[0], chunk)])


def candidate_parameters(key: jax.Array, mean: np.ndarray, std: np.ndarray,
                         n: int) -> np.ndarray:
    """n parameter vectors drawn from N(mean, diag std^2), (n, P)."""
    noise = np.asarray(jax.random.normal(key, (n, mean.shape[0])), np.float64)
    return mean[None] + std[None] * noise

