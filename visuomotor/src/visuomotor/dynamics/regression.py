"""Per-step linear-Gaussian dynamics fit with a normal-inverse-Wishart prior (Appendix A.3).

For each step t = 0..T-2 a joint Gaussian is fitted to the N points
p = [x_t; u_t; x_{t+1}] (D = dX + dU + dX) as the NIW posterior

    mu    = (m mu0 + N mu_hat) / (N + m)
    Sigma = (Phi + N Sigma_hat + N m / (N + m) (mu_hat - mu0)(mu_hat - mu0)^T) / (N + n0)

(Sigma_hat the biased empirical covariance), and conditioned on [x_t; u_t] to give
x_{t+1} ~ N(F_t [x_t; u_t] + f_t, cov_t). With m = n0 = 0 and Phi = 0 (no prior) this is
ordinary least squares with the maximum-likelihood noise covariance.

Differences from the authors' code: the mean is the NIW posterior mean (the old code
keeps the empirical mean, so even an infinitely strong prior would not give the prior's
offset f), and only the diagonal of the xu block is regularised (the old code adds the
regulariser to every entry of that block).
"""

from __future__ import annotations

from functools import partial
from typing import Protocol, runtime_checkable

import jax
import jax.numpy as jnp

from visuomotor.dynamics.linear import LinearDynamics
from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class NIWPrior:
    """Normal-inverse-Wishart prior over a joint Gaussian; leading axes batch over steps.

    Shapes: mu0 (..., D), Phi (..., D, D), m (...), n0 (...). `Phi` is the scale matrix
    (n0 times the prior covariance), `m` the pseudo-count of the mean, `n0` that of the
    covariance.
    """

    mu0: jax.Array
    Phi: jax.Array
    m: jax.Array
    n0: jax.Array

    @classmethod
    def vague(cls, dim: int) -> NIWPrior:
        """The zero prior: the fit reduces to the empirical mean and covariance."""
        return cls(
            mu0=jnp.zeros(dim), Phi=jnp.zeros((dim, dim)), m=jnp.asarray(0.0), n0=jnp.asarray(0.0)
        )

    @classmethod
    def from_gaussian(cls, mean: jax.Array, cov: jax.Array, strength: float) -> NIWPrior:
        """A prior worth `strength` pseudo-samples of N(mean, cov) (m = n0 = strength)."""
        s = jnp.asarray(strength, dtype=jnp.float64)
        return cls(mu0=jnp.asarray(mean), Phi=s * jnp.asarray(cov), m=s, n0=s)


@runtime_checkable
class DynamicsPrior(Protocol):
    """Anything that gives a NIW prior for one step from that step's points.

    A prior may also define `step_priors(points (S, N, D)) -> NIWPrior` batched over S
    steps; `fit_dynamics` uses it when present (one call for all steps).
    """

    def step_prior(self, points: jax.Array) -> NIWPrior:
        """points (N, D) = [x_t, u_t, x_{t+1}] -> NIWPrior with mu0 (D,), Phi (D, D)."""
        ...


def _symmetrize(a: jax.Array) -> jax.Array:
    return 0.5 * (a + jnp.swapaxes(a, -1, -2))


def fit_gaussian_niw(points: jax.Array, prior: NIWPrior) -> tuple[jax.Array, jax.Array]:
    """NIW posterior mean and covariance of points (N, D) -> mu (D,), Sigma (D, D)."""
    n = points.shape[0]
    mu_hat = jnp.mean(points, axis=0)
    diff = points - mu_hat
    emp = diff.T @ diff  # N * Sigma_hat
    d = mu_hat - prior.mu0
    mu = (prior.m * prior.mu0 + n * mu_hat) / (n + prior.m)
    sigma = (prior.Phi + emp + (n * prior.m / (n + prior.m)) * jnp.outer(d, d)) / (n + prior.n0)
    return mu, _symmetrize(sigma)


def condition_gaussian(
    mu: jax.Array, sigma: jax.Array, d_in: int, regularization: float = 1e-6
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Condition N(mu (D,), sigma (D, D)) on its first d_in entries.

    Returns F (D - d_in, d_in), f (D - d_in,), cov (D - d_in, D - d_in) with
    y | x ~ N(F x + f, cov). `regularization` * I is added to the diagonal of the input
    block only, before conditioning.
    """
    s_xx = sigma[:d_in, :d_in] + regularization * jnp.eye(d_in)
    s_xy = sigma[:d_in, d_in:]
    s_yy = sigma[d_in:, d_in:]
    chol = jnp.linalg.cholesky(s_xx)
    F = jax.scipy.linalg.cho_solve((chol, True), s_xy).T
    f = mu[d_in:] - F @ mu[:d_in]
    cov = _symmetrize(s_yy - F @ s_xy)
    return F, f, cov


def _fit_steps(
    points: jax.Array, prior: NIWPrior, d_in: int, regularization: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """points (S, N, D), prior batched over S -> F (S, dY, d_in), f (S, dY), cov (S, dY, dY)."""

    def one(pts: jax.Array, pr: NIWPrior) -> tuple[jax.Array, jax.Array, jax.Array]:
        mu, sigma = fit_gaussian_niw(pts, pr)
        return condition_gaussian(mu, sigma, d_in, regularization)

    return jax.vmap(one)(points, prior)


def transition_points(x: jax.Array, u: jax.Array) -> jax.Array:
    """x (N, T, dX), u (N, T, dU) -> points (T-1, N, dX+dU+dX) = [x_t, u_t, x_{t+1}]."""
    pts = jnp.concatenate([x[:, :-1], u[:, :-1], x[:, 1:]], axis=-1)
    return jnp.swapaxes(pts, 0, 1)


def broadcast_prior(prior: NIWPrior, steps: int, dim: int) -> NIWPrior:
    def expand(a: jax.Array, event_ndim: int) -> jax.Array:
        a = jnp.asarray(a, dtype=jnp.float64)
        return jnp.broadcast_to(a, (steps, *a.shape[a.ndim - event_ndim :]))

    out = NIWPrior(
        mu0=expand(prior.mu0, 1),
        Phi=expand(prior.Phi, 2),
        m=expand(prior.m, 0),
        n0=expand(prior.n0, 0),
    )
    if out.mu0.shape[-1] != dim:
        raise ValueError(f"prior has dimension {out.mu0.shape[-1]}, points have {dim}")
    return out


def step_priors(prior: DynamicsPrior | NIWPrior, points: jax.Array) -> NIWPrior:
    """Evaluate a prior for every step: points (S, N, D) -> NIWPrior batched over S."""
    steps, _, dim = points.shape
    if isinstance(prior, NIWPrior):
        return broadcast_prior(prior, steps, dim)
    batched = getattr(prior, "step_priors", None)
    if batched is not None:
        return broadcast_prior(batched(points), steps, dim)
    per_step = [prior.step_prior(points[t]) for t in range(steps)]
    return broadcast_prior(jax.tree_util.tree_map(lambda *a: jnp.stack(a), *per_step), steps, dim)


def _given_prior(points: jax.Array, prior: NIWPrior) -> NIWPrior:
    """`prior_fn` for a prior that does not depend on the points."""
    return prior


@partial(jax.jit, static_argnames=("prior_fn",))
def _fit_all(
    x: jax.Array, u: jax.Array, prior_fn, prior_args: tuple, regularization: jax.Array
) -> LinearDynamics:
    """The whole fit in one compiled call: points, per-step priors, posterior, conditioning."""
    dx = x.shape[2]
    points = transition_points(x, u)
    steps, _, dim = points.shape
    niw = broadcast_prior(prior_fn(points, *prior_args), steps, dim)
    F, f, cov = _fit_steps(points, niw, dx + u.shape[2], regularization)
    pad = [(0, 1)] + [(0, 0)] * 2
    return LinearDynamics(F=jnp.pad(F, pad), f=jnp.pad(f, pad[:2]), cov=jnp.pad(cov, pad))


def fit_dynamics(
    x: jax.Array,
    u: jax.Array,
    prior: DynamicsPrior | NIWPrior | None = None,
    regularization: float = 1e-6,
) -> LinearDynamics:
    """Fit time-varying linear-Gaussian dynamics to samples x (N, T, dX), u (N, T, dU).

    `prior` is a `DynamicsPrior` (evaluated at each step's points, e.g. a `GMMPrior`
    already updated with these samples), a fixed `NIWPrior` (unbatched: shared by all
    steps; or batched over the T-1 steps), or None (least squares). Returns
    `LinearDynamics` with F (T, dX, dX+dU), f (T, dX), cov (T, dX, dX); the last step,
    which has no successor, is zero.

    A prior that defines `jax_step_priors() -> (fn, args)`, with `fn(points (S, N, D),
    *args) -> NIWPrior` a pure, hashable (module-level) function, is evaluated inside the
    same compiled call as the fit (one dispatch per call, compiled once per shape).
    """
    x = jnp.asarray(x, dtype=jnp.float64)
    u = jnp.asarray(u, dtype=jnp.float64)
    if x.ndim != 3 or u.ndim != 3 or x.shape[:2] != u.shape[:2]:
        raise ValueError(f"expected x (N, T, dX) and u (N, T, dU), got {x.shape} and {u.shape}")
    _, horizon, dx = x.shape
    du = u.shape[2]
    if horizon < 2:
        raise ValueError("need at least two time steps")
    reg = jnp.asarray(regularization, dtype=jnp.float64)
    if prior is None:
        prior = NIWPrior.vague(2 * dx + du)
    if isinstance(prior, NIWPrior):
        return _fit_all(x, u, _given_prior, (prior,), reg)
    jittable = getattr(prior, "jax_step_priors", None)
    if jittable is not None:
        fn, args = jittable()
        return _fit_all(x, u, fn, tuple(args), reg)
    points = transition_points(x, u)
    niw = step_priors(prior, points)
    return _fit_all(x, u, _given_prior, (niw,), reg)
