"""The network policy as a time-varying linear-Gaussian controller around the samples.

The KL terms of the trajectory step (BADMM's nu_t KL(p || pi), mirror descent's bound)
need pi(u_t | x_t) in the controllers' form. Per step t, a Gaussian is fitted to the
points [x_t; mu_pi(o_t)] of the samples (normal-inverse-Wishart, with an optional prior
as for the dynamics) and conditioned on x_t: pi(u_t | x_t) ~ N(K_t x_t + k_t, S_t), S_t
being the fit's residual (how far the network is from linear there) plus the policy's
own covariance.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.regression import (
    NIWPrior,
    broadcast_prior,
    condition_gaussian,
    fit_gaussian_niw,
)


def linearize_policy(x: jax.Array, policy_mean: jax.Array, policy_cov: jax.Array,
                     prior: NIWPrior | None = None,
                     regularization: float = 1e-6) -> LinearGaussianController:
    """x (N, T, dX) the samples' states, policy_mean (N, T, dU) the policy's mean action
    on their observations, policy_cov (dU, dU); `prior` (over [x; u], unbatched) pulls
    each step's fit toward it. Returns K (T, dU, dX), k (T, dU), cov (T, dU, dU)."""
    x = jnp.asarray(x, jnp.float64)
    u = jnp.asarray(policy_mean, jnp.float64)
    d_x, d_u = x.shape[-1], u.shape[-1]
    points = jnp.swapaxes(jnp.concatenate([x, u], axis=-1), 0, 1)  # (T, N, dX + dU)
    prior = prior if prior is not None else NIWPrior.vague(d_x + d_u)
    priors = broadcast_prior(prior, points.shape[0], d_x + d_u)

    def one(step_points: jax.Array, step_prior: NIWPrior):
        mu, sigma = fit_gaussian_niw(step_points, step_prior)
        return condition_gaussian(mu, sigma, d_x, regularization)

    K, k, residual = jax.vmap(one)(points, priors)
    cov = residual + jnp.asarray(policy_cov, jnp.float64)[None]
    return LinearGaussianController.from_covariance(K, k, cov)
