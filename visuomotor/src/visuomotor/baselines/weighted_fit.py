"""Refitting a time-varying linear-Gaussian controller to weighted samples.

The M-step of the sample-based prior methods (CEM, RWR, REPS): at each step t, the
weighted maximum-likelihood Gaussian u_t ~ N(K_t x_t + k_t, cov_t) of the samples,
shrunk toward the previous controller as a conjugate prior worth `ridge` samples would.
With weights w the samples count as n = 1 / sum w^2 (the effective sample size), and

    K_t   = (n S_ux + r s K_prev) (n S_xx + r s I)^-1,   s = trace(S_xx) / dX,
    cov_t = (n S_res + r cov_prev) / (n + r) + min_variance I,

with r = `ridge`, S the weighted (co)variances of the samples and of the residuals
u - K x - k. Without the pull, fewer effective samples than state dimensions (the
20 rollouts on the octopus's 50-D state, a fifth of them for CEM) give gains fitted to
noise and a covariance that collapses in one iteration; r -> infinity keeps the
previous gains and covariance and moves only k_t.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.controllers import LinearGaussianController


@jax.jit
def _fit_step(x, u, w, K_prev, cov_prev, ridge, min_variance):
    """One step: x (N, dX), u (N, dU), w (N,) summing to 1, K_prev (dU, dX), cov_prev
    (dU, dU)."""
    dX, dU = x.shape[1], u.shape[1]
    n = 1.0 / jnp.sum(w * w)
    mu_x, mu_u = w @ x, w @ u
    dx, du = x - mu_x, u - mu_u
    Sxx = (dx * w[:, None]).T @ dx
    Sux = (du * w[:, None]).T @ dx
    prior = ridge * (jnp.trace(Sxx) / dX + 1e-12)
    K = jnp.linalg.solve(n * Sxx + prior * jnp.eye(dX), (n * Sux + prior * K_prev).T).T
    k = mu_u - K @ mu_x
    r = u - x @ K.T - k
    cov = (n * ((r * w[:, None]).T @ r) + ridge * cov_prev) / (n + ridge)
    cov = cov + min_variance * jnp.eye(dU)
    return K, k, 0.5 * (cov + cov.T)


_fit_steps = jax.jit(jax.vmap(_fit_step, in_axes=(1, 1, 1, 0, 0, None, None)))


def fit_controller(x, u, weights, previous: LinearGaussianController, ridge: float = 20.0,
                   min_variance: float = 1e-6) -> LinearGaussianController:
    """The controller fitted to samples x (N, T, dX), u (N, T, dU) with weights (N, T)
    (each column summing to 1), pulled toward `previous`."""
    K, k, cov = _fit_steps(jnp.asarray(x), jnp.asarray(u), jnp.asarray(weights),
                           previous.K, previous.cov, float(ridge), float(min_variance))
    return LinearGaussianController.from_covariance(K, k, cov)
