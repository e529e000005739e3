"""Initial-state distribution fitted from sampled x_0 (optionally shrunk toward a prior)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.dynamics.linear import InitialState
from visuomotor.dynamics.regression import NIWPrior, fit_gaussian_niw


def fit_initial_state(
    x0: jax.Array,
    prior: NIWPrior | None = None,
    regularization: float = 1e-6,
    diagonal: bool = False,
) -> InitialState:
    """Fit x_0 ~ N(mean, cov) to samples x0 (N, dX).

    Without a prior: the sample mean and the maximum-likelihood (1/N) covariance. With a
    `NIWPrior` (mu0 (dX,), Phi (dX, dX), m, n0), its posterior mean and covariance, as in
    the dynamics fit. `diagonal` keeps only the variances (as the authors' code does);
    then `regularization` * I is added, so the covariance is positive definite even
    from one sample.
    """
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    if x0.ndim != 2:
        raise ValueError(f"expected x0 (N, dX), got {x0.shape}")
    dx = x0.shape[1]
    mean, cov = fit_gaussian_niw(x0, NIWPrior.vague(dx) if prior is None else prior)
    if diagonal:
        cov = jnp.diag(jnp.diagonal(cov))
    return InitialState(mean=mean, cov=cov + regularization * jnp.eye(dx))
