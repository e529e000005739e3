"""Gaussian mixture fitted by EM (jit-compiled, float64), with warm start and re-seeding.

EM ascends the penalised log-likelihood

    L(theta) = sum_i log sum_k w_k N(p_i | mu_k, Sigma_k) - 1/2 psi sum_k tr(Sigma_k^{-1}),

psi = regularization * M / K. The penalty (an improper inverse-Wishart term) makes the
regularised M-step exact, Sigma_k = S_k + psi / N_k * I with S_k the weighted covariance
and N_k the cluster's mass, so L never decreases (a cluster of average mass M / K gets
exactly +regularization * I, as in the reference; adding a fixed epsilon * I after an
ordinary M-step would not be an exact M-step, and EM could then go downhill on the
nearly degenerate [x, u, x'] data). A cluster whose weight falls below min_mass / K is
re-seeded on the worst-explained point with the data's covariance; that step can lower L
and is recorded in `GMMFit.reseeded`.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp

from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class GMMState:
    """Mixture parameters. Shapes: weights (K,), means (K, D), covs (K, D, D)."""

    weights: jax.Array
    means: jax.Array
    covs: jax.Array

    @property
    def num_clusters(self) -> int:
        return self.weights.shape[0]


@pytree_dataclass
class GMMFit:
    """Result of `gmm_em`.

    state: the last evaluated model (its objective is the last finite entry of loglik).
    loglik (iterations,): penalised log-likelihood before each M-step; NaN after convergence.
    reseeded (iterations,): number of clusters re-seeded after the M-step of that iteration.
    """

    state: GMMState
    loglik: jax.Array
    reseeded: jax.Array

    @property
    def num_iterations(self) -> int:
        return int(jnp.sum(jnp.isfinite(self.loglik)))


def _log_gaussians(state: GMMState, points: jax.Array) -> tuple[jax.Array, jax.Array]:
    """log N(p_i | mu_k, Sigma_k) (M, K) and tr(Sigma_k^{-1}) (K,)."""
    dim = points.shape[-1]
    chol = jnp.linalg.cholesky(state.covs)  # (K, D, D)
    eye = jnp.broadcast_to(jnp.eye(dim), state.covs.shape)
    # One small triangular solve per cluster, then matmuls (far faster on CPU than a
    # batched triangular solve against all M points).
    inv_chol = jax.scipy.linalg.solve_triangular(chol, eye, lower=True)  # (K, D, D)
    diff = points[None, :, :] - state.means[:, None, :]  # (K, M, D)
    z = jnp.einsum("kmd,ked->kme", diff, inv_chol)
    maha = jnp.sum(z**2, axis=2)  # (K, M)
    logdet = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol, axis1=1, axis2=2)), axis=1)
    logn = -0.5 * (maha + logdet[:, None] + dim * math.log(2.0 * math.pi))
    trace_inv = jnp.sum(inv_chol**2, axis=(1, 2))
    return logn.T, trace_inv


def log_responsibilities(state: GMMState, points: jax.Array) -> jax.Array:
    """Posterior log-probabilities of each cluster for points (M, D) -> (M, K)."""
    logn, _ = _log_gaussians(state, points)
    logjoint = logn + jnp.log(state.weights)[None, :]
    return logjoint - jax.scipy.special.logsumexp(logjoint, axis=1, keepdims=True)


def _e_step(
    state: GMMState, points: jax.Array, psi: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """-> penalised log-likelihood (), log responsibilities (M, K), log p(p_i) (M,)."""
    logn, trace_inv = _log_gaussians(state, points)
    logjoint = logn + jnp.log(state.weights)[None, :]
    logp = jax.scipy.special.logsumexp(logjoint, axis=1)
    objective = jnp.sum(logp) - 0.5 * psi * jnp.sum(trace_inv)
    return objective, logjoint - logp[:, None], logp


def _m_step(log_resp: jax.Array, points: jax.Array, psi: jax.Array) -> GMMState:
    num, dim = points.shape
    resp = jnp.exp(log_resp)  # (M, K)
    mass = jnp.sum(resp, axis=0)  # (K,)
    safe = jnp.maximum(mass, jnp.finfo(points.dtype).tiny)
    means = (resp.T @ points) / safe[:, None]
    diff = points[None, :, :] - means[:, None, :]  # (K, M, D)
    scatter = jnp.einsum("kmd,kme->kde", diff * resp.T[:, :, None], diff)
    covs = (scatter + psi * jnp.eye(dim)) / safe[:, None, None]
    covs = 0.5 * (covs + jnp.swapaxes(covs, 1, 2))
    return GMMState(weights=mass / num, means=means, covs=covs)


def _data_covariance(points: jax.Array, regularization: float | jax.Array) -> jax.Array:
    diff = points - jnp.mean(points, axis=0)
    cov = diff.T @ diff / points.shape[0] + regularization * jnp.eye(points.shape[1])
    return 0.5 * (cov + cov.T)


def _reseed(
    state: GMMState, points: jax.Array, logp: jax.Array, min_mass: float, regularization: jax.Array
) -> tuple[GMMState, jax.Array]:
    """Move clusters lighter than min_mass / K onto the worst-explained points."""
    k = state.weights.shape[0]
    dead = state.weights < min_mass / k
    order = jnp.argsort(logp)  # worst-explained first
    rank = jnp.clip(jnp.cumsum(dead) - 1, 0, points.shape[0] - 1)
    seeds = points[order[rank]]  # (K, D)
    means = jnp.where(dead[:, None], seeds, state.means)
    covs = jnp.where(dead[:, None, None], _data_covariance(points, regularization), state.covs)
    weights = jnp.where(dead, 1.0 / k, state.weights)
    return GMMState(weights=weights / jnp.sum(weights), means=means, covs=covs), jnp.sum(dead)


@partial(jax.jit, static_argnames=("num_clusters",))
def kmeanspp_init(
    key: jax.Array, points: jax.Array, num_clusters: int, regularization: float = 1e-6
) -> GMMState:
    """k-means++ centres, the data's covariance for every cluster, uniform weights."""
    num, dim = points.shape
    key, sub = jax.random.split(key)
    first = points[jax.random.randint(sub, (), 0, num)]
    centres = jnp.zeros((num_clusters, dim), points.dtype).at[0].set(first)
    d2 = jnp.sum((points - first) ** 2, axis=1)

    def body(i, carry):
        centres, d2, key = carry
        key, sub = jax.random.split(key)
        total = jnp.sum(d2)
        p = jnp.where(total > 0, d2 / jnp.where(total > 0, total, 1.0), 1.0 / num)
        c = points[jax.random.choice(sub, num, p=p)]
        return centres.at[i].set(c), jnp.minimum(d2, jnp.sum((points - c) ** 2, axis=1)), key

    centres, _, _ = jax.lax.fori_loop(1, num_clusters, body, (centres, d2, key))
    cov = _data_covariance(points, regularization)
    return GMMState(
        weights=jnp.full((num_clusters,), 1.0 / num_clusters),
        means=centres,
        covs=jnp.broadcast_to(cov, (num_clusters, dim, dim)),
    )


@partial(jax.jit, static_argnames=("iterations",))
def _em(
    points: jax.Array,
    init: GMMState,
    iterations: int,
    tol: jax.Array,
    regularization: jax.Array,
    min_mass: jax.Array,
) -> GMMFit:
    num = points.shape[0]
    k = init.weights.shape[0]
    psi = regularization * num / k

    def cond(carry):
        i, _, _, _, _, done = carry
        return jnp.logical_and(i < iterations, jnp.logical_not(done))

    def body(carry):
        i, state, loglik, reseeded, prev_reseeded, _ = carry
        objective, log_resp, logp = _e_step(state, points, psi)
        loglik = loglik.at[i].set(objective)
        prev = loglik[jnp.maximum(i - 1, 0)]
        small = jnp.abs(objective - prev) <= tol * jnp.abs(prev)
        converged = (i > 0) & (prev_reseeded == 0) & small
        done = converged | (i == iterations - 1) | ~jnp.isfinite(objective)

        def advance(state: GMMState) -> tuple[GMMState, jax.Array]:
            new = _m_step(log_resp, points, psi)
            new, count = _reseed(new, points, logp, min_mass, regularization)
            return new, count.astype(jnp.int32)

        def stay(state: GMMState) -> tuple[GMMState, jax.Array]:
            return state, jnp.zeros((), jnp.int32)

        state, count = jax.lax.cond(done, stay, advance, state)
        reseeded = reseeded.at[i].set(count)
        return i + 1, state, loglik, reseeded, count, done

    carry = (
        jnp.zeros((), jnp.int32),
        init,
        jnp.full((iterations,), jnp.nan),
        jnp.zeros((iterations,), jnp.int32),
        jnp.zeros((), jnp.int32),
        jnp.zeros((), bool),
    )
    _, state, loglik, reseeded, _, _ = jax.lax.while_loop(cond, body, carry)
    return GMMFit(state=state, loglik=loglik, reseeded=reseeded)


def gmm_em(
    points: jax.Array,
    init: GMMState | None = None,
    num_clusters: int | None = None,
    *,
    key: jax.Array | None = None,
    iterations: int = 100,
    tol: float = 1e-5,
    regularization: float = 1e-6,
    min_mass: float = 1e-4,
) -> GMMFit:
    """Fit a K-component Gaussian mixture to points (M, D) by EM.

    Warm-starts from `init` when given (K is then init's), else starts from k-means++
    centres drawn with `key` (default PRNGKey(0)). Stops after `iterations` E-steps or
    once the objective changes by at most tol * |objective| (not right after a re-seed).
    """
    points = jnp.asarray(points, dtype=jnp.float64)
    if init is None:
        if num_clusters is None:
            raise ValueError("give num_clusters or init")
        key = jax.random.PRNGKey(0) if key is None else key
        init = kmeanspp_init(key, points, num_clusters, regularization)
    elif num_clusters is not None and num_clusters != init.num_clusters:
        raise ValueError(f"init has {init.num_clusters} clusters, asked for {num_clusters}")
    f64 = partial(jnp.asarray, dtype=jnp.float64)
    init = jax.tree_util.tree_map(f64, init)
    return _em(points, init, iterations, f64(tol), f64(regularization), f64(min_mass))
