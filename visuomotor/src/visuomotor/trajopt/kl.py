"""Closed-form KL between two linear-Gaussian controllers under given state marginals."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.controllers import LinearGaussianController


def _logdet_from_chol(chol: jax.Array) -> jax.Array:
    return 2.0 * jnp.sum(jnp.log(jnp.abs(jnp.diagonal(chol, axis1=-2, axis2=-1))), axis=-1)


@jax.jit
def controller_kl_per_step(
    new: LinearGaussianController,
    old: LinearGaussianController,
    mu: jax.Array,
    sigma: jax.Array,
) -> jax.Array:
    """E_{x_t ~ N(mu_x, sigma_xx)} KL(p_new(u|x_t) || p_old(u|x_t)), clipped at >= 0.

    new, old: K (T, dU, dX), k (T, dU), cov / chol / inv_cov (T, dU, dU);
    mu (T, n) and sigma (T, n, n): marginals of [x; u] (only the state block is used), n >= dX.
    Returns (T,). With dK = K_new - K_old, dk = k_new - k_old, P = old precision:
    1/2 [tr(P S_new) + (dK m + dk)^T P (dK m + dk) + tr(dK^T P dK Sxx) - dU
    + log det S_old - log det S_new].
    """
    dU, dX = new.K.shape[-2:]
    mx, Sxx = mu[:, :dX], sigma[:, :dX, :dX]
    P = old.inv_cov
    dK = new.K - old.K
    dm = jnp.einsum("tux,tx->tu", dK, mx) + new.k - old.k
    trace_cov = jnp.einsum("tij,tji->t", P, new.cov)
    mean_term = jnp.einsum("ti,tij,tj->t", dm, P, dm)
    gain_term = jnp.einsum("tij,tjx,txy,tiy->t", P, dK, Sxx, dK)
    logdet = _logdet_from_chol(old.chol) - _logdet_from_chol(new.chol)
    kl = 0.5 * (trace_cov + mean_term + gain_term - dU + logdet)
    return jnp.maximum(kl, 0.0)


@jax.jit
def trajectory_kl(
    new: LinearGaussianController,
    old: LinearGaussianController,
    mu: jax.Array,
    sigma: jax.Array,
) -> jax.Array:
    """KL(p_new(tau) || p_old(tau)) for two controllers on the same dynamics and initial
    state, with mu (T, n), sigma (T, n, n) the marginals of p_new: the sum over t of
    `controller_kl_per_step` (each term clipped at >= 0). Returns ()."""
    return jnp.sum(controller_kl_per_step(new, old, mu, sigma))
