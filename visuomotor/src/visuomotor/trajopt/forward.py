"""Forward pass: the Gaussian marginals of [x_t; u_t] under a linear-Gaussian controller."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import InitialState, LinearDynamics
from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class TrajectoryMarginals:
    """p(x_t, u_t) = N(mu_t, sigma_t) for t = 0..T-1. Shapes: mu (T, n), sigma (T, n, n),
    n = dX + dU, state first."""

    mu: jax.Array
    sigma: jax.Array


@jax.jit
def forward(
    controller: LinearGaussianController, dynamics: LinearDynamics, initial: InitialState
) -> TrajectoryMarginals:
    """Propagate x_0 ~ N(mean, cov) through u_t ~ N(K_t x_t + k_t, S_t) and
    x_{t+1} ~ N(F_t [x_t; u_t] + f_t, W_t).

    controller: K (T, dU, dX), k (T, dU), cov (T, dU, dU); dynamics: F (T, dX, n), f (T, dX),
    cov (T, dX, dX) (step T-1 unused); initial: mean (dX,), cov (dX, dX).
    Returns mu (T, n), sigma (T, n, n) (symmetrised).
    """

    def joint(mx, Sx, K, k, S):
        mu = jnp.concatenate([mx, K @ mx + k])
        SxKt = Sx @ K.T
        top = jnp.concatenate([Sx, SxKt], axis=1)
        bottom = jnp.concatenate([SxKt.T, K @ SxKt + S], axis=1)
        sigma = jnp.concatenate([top, bottom], axis=0)
        return mu, 0.5 * (sigma + sigma.T)

    def step(carry, inputs):
        mx, Sx = carry
        K, k, S, F, f, W = inputs
        mu, sigma = joint(mx, Sx, K, k, S)
        mx_next = F @ mu + f
        Sx_next = F @ sigma @ F.T + W
        return (mx_next, 0.5 * (Sx_next + Sx_next.T)), (mu, sigma)

    init = (jnp.asarray(initial.mean), jnp.asarray(initial.cov))
    xs = (controller.K, controller.k, controller.cov, dynamics.F, dynamics.f, dynamics.cov)
    _, (mu, sigma) = lax.scan(step, init, xs)
    return TrajectoryMarginals(mu=mu, sigma=sigma)
