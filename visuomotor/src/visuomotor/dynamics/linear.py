"""Time-varying linear-Gaussian dynamics and the initial-state distribution."""

from __future__ import annotations

import jax

from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class LinearDynamics:
    """x_{t+1} ~ N(F_t [x_t; u_t] + f_t, cov_t), for t = 0..T-1 (the last step is unused).

    Shapes: F (T, dX, dX+dU), f (T, dX), cov (T, dX, dX).
    """

    F: jax.Array
    f: jax.Array
    cov: jax.Array


@pytree_dataclass
class InitialState:
    """x_0 ~ N(mean, cov). Shapes: mean (dX,), cov (dX, dX)."""

    mean: jax.Array
    cov: jax.Array
