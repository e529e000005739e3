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


def inv_lower_triangular(chol: jax.Array) -> jax.Array:
    """Inverse of lower-triangular matrices (..., n, n) by forward substitution, one row
    at a time: X[i] = (e_i - L[i, :i] X[:i]) / L[i, i].

    Unlike `solve_triangular`, which calls LAPACK/OpenBLAS trsm on CPU, this stays inside
    XLA: OpenBLAS's own worker threads, competing with XLA's on a small shared machine,
    made the batched trsm take anywhere from 1 ms to 200 ms per call.
    """
    n = chol.shape[-1]
    eye = jnp.eye(n, dtype=chol.dtype)

    def row(i, inv):
        l_i = jax.lax.dynamic_index_in_dim(chol, i, axis=-2, keepdims=False)  # (..., n)
        x_i = (eye[i] - jnp.einsum("...j,...jd->...d", l_i, inv)) / l_i[..., i, None]
        return jax.lax.dynamic_update_index_in_dim(inv, x_i, i, axis=-2)

    return jax.lax.fori_loop(0, n, row, jnp.zeros_like(chol))


def _log_gaussians(state: GMMState, points: jax.Array) -> tuple[jax.Array, jax.Array]:
    """log N(p_i | mu_k, Sigma_k) (M, K) and tr(Sigma_k^{-1}) (K,)."""
    dim = points.shape[-1]
    chol = jnp.linalg.cholesky(state.covs)  # (K, D, D)
    # Invert each cluster's factor, then matmuls (far faster on CPU than a batched
    # triangular solve against all M points).
    inv_chol = inv_lower_triangular(chol)  # (K, D, D)
    diff = points[None, :, :] - state.means[:, None, :]  # (K, M, D)
    z = jnp.einsum("kmd,ked->kme", diff, inv_chol)
    maha = jnp.sum(z**2, axis=2)  # (K, M)
    logdet = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol, axis1=1, axis2=2)), axis=1)
    logn = -0.5 * (maha + logdet[:, None] + dim * math.log(2.0 * math.pi))
    trace_inv = jnp.sum(inv_chol**2, axis=(1, 2))
    return logn.T, trace_inv


def log_responsibilities(state: GMMState, points: jax.Array) -> jax.Array:
    """Posterior log-probabilities of each cluster for points (M, D) -> (M, K).

    Clusters of weight 0 (inactive padding) get -inf."""
    logn, _ = _log_gaussians(state, points)
    logjoint = logn + jnp.log(state.weights)[None, :]
    return logjoint - jax.scipy.special.logsumexp(logjoint, axis=1, keepdims=True)


def _e_step(
    state: GMMState, points: jax.Array, point_weights: jax.Array, active: jax.Array, psi: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """-> penalised log-likelihood (), log responsibilities (M, K), log p(p_i) (M,).

    Points of weight 0 and inactive clusters (weight 0, mask False) do not contribute."""
    logn, trace_inv = _log_gaussians(state, points)
    logjoint = logn + jnp.log(state.weights)[None, :]  # -inf for inactive clusters
    logp = jax.scipy.special.logsumexp(logjoint, axis=1)
    objective = jnp.sum(point_weights * logp) - 0.5 * psi * jnp.sum(
        jnp.where(active, trace_inv, 0.0)
    )
    return objective, logjoint - logp[:, None], logp


def _m_step(
    log_resp: jax.Array, points: jax.Array, point_weights: jax.Array, active: jax.Array,
    psi: jax.Array,
) -> GMMState:
    dim = points.shape[1]
    resp = jnp.exp(log_resp) * point_weights[:, None]  # (M, K)
    mass = jnp.sum(resp, axis=0)  # (K,)
    safe = jnp.maximum(mass, jnp.finfo(points.dtype).tiny)
    means = (resp.T @ points) / safe[:, None]
    # sqrt(r_ik) (p_i - mu_k): one symmetric product per cluster (half the work of
    # weighting one factor and multiplying two different (K, M, D) arrays)
    scaled = (points[None, :, :] - means[:, None, :]) * jnp.sqrt(resp).T[:, :, None]
    scatter = jnp.einsum("kmd,kme->kde", scaled, scaled)
    covs = (scatter + psi * jnp.eye(dim)) / safe[:, None, None]
    covs = 0.5 * (covs + jnp.swapaxes(covs, 1, 2))
    return _mask_clusters(
        GMMState(weights=mass / jnp.sum(point_weights), means=means, covs=covs), active
    )


def _mask_clusters(state: GMMState, active: jax.Array) -> GMMState:
    """Inactive clusters: weight 0, mean 0, identity covariance (finite, never chosen)."""
    dim = state.means.shape[1]
    return GMMState(
        weights=jnp.where(active, state.weights, 0.0),
        means=jnp.where(active[:, None], state.means, 0.0),
        covs=jnp.where(active[:, None, None], state.covs, jnp.eye(dim)),
    )


def _data_covariance(
    points: jax.Array, point_weights: jax.Array, regularization: float | jax.Array
) -> jax.Array:
    total = jnp.sum(point_weights)
    diff = points - (point_weights @ points) / total
    cov = (diff * point_weights[:, None]).T @ diff / total
    cov = cov + regularization * jnp.eye(points.shape[1])
    return 0.5 * (cov + cov.T)


def _reseed(
    state: GMMState, points: jax.Array, point_weights: jax.Array, active: jax.Array,
    logp: jax.Array, min_mass: float, cov: jax.Array,
) -> tuple[GMMState, jax.Array]:
    """Move active clusters lighter than min_mass / K onto the worst-explained points."""
    k = jnp.sum(active)
    valid = point_weights > 0
    dead = active & (state.weights < min_mass / k)
    order = jnp.argsort(jnp.where(valid, logp, jnp.inf))  # worst-explained first, padding last
    rank = jnp.clip(jnp.cumsum(dead) - 1, 0, jnp.sum(valid) - 1)
    seeds = points[order[rank]]  # (K, D)
    means = jnp.where(dead[:, None], seeds, state.means)
    covs = jnp.where(dead[:, None, None], cov, state.covs)
    weights = jnp.where(dead, 1.0 / k, state.weights)
    return GMMState(weights=weights / jnp.sum(weights), means=means, covs=covs), jnp.sum(dead)


@partial(jax.jit, static_argnames=("num_clusters",))
def kmeanspp_init(
    key: jax.Array,
    points: jax.Array,
    num_clusters: int,
    regularization: float = 1e-6,
    point_weights: jax.Array | None = None,
    num_active: int | jax.Array | None = None,
) -> GMMState:
    """k-means++ centres, the data's covariance for every cluster, uniform weights.

    With `point_weights` (M,), points of weight 0 are never chosen as centres (padding;
    the valid points must come first); with `num_active`, only the first num_active of
    the num_clusters clusters are initialised, the rest are inactive (weight 0, mean 0,
    identity covariance). Both may be traced, so one compilation serves every number of
    valid points and of active clusters.
    """
    num, dim = points.shape
    if point_weights is None:
        point_weights = jnp.ones((num,), points.dtype)
    if num_active is None:
        num_active = num_clusters
    valid = point_weights > 0
    n_valid = jnp.sum(valid)
    key, sub = jax.random.split(key)
    first = points[jax.random.randint(sub, (), 0, n_valid)]
    centres = jnp.zeros((num_clusters, dim), points.dtype).at[0].set(first)
    d2 = jnp.where(valid, jnp.sum((points - first) ** 2, axis=1), 0.0)

    def body(i, carry):
        centres, d2, key = carry
        key, sub = jax.random.split(key)
        total = jnp.sum(d2)
        p = jnp.where(total > 0, d2 / jnp.where(total > 0, total, 1.0), valid / n_valid)
        c = points[jax.random.choice(sub, num, p=p)]
        d2 = jnp.where(valid, jnp.minimum(d2, jnp.sum((points - c) ** 2, axis=1)), 0.0)
        return centres.at[i].set(c), d2, key

    centres, _, _ = jax.lax.fori_loop(1, num_active, body, (centres, d2, key))
    cov = _data_covariance(points, point_weights, regularization)
    active = jnp.arange(num_clusters) < num_active
    state = GMMState(
        weights=jnp.full((num_clusters,), 1.0, points.dtype) / num_active,
        means=centres,
        covs=jnp.broadcast_to(cov, (num_clusters, dim, dim)),
    )
    return _mask_clusters(state, active)


@partial(jax.jit, static_argnames=("iterations",))
def _em(
    points: jax.Array,
    point_weights: jax.Array,
    init: GMMState,
    active: jax.Array,
    iterations: int,
    max_iterations: jax.Array,
    tol: jax.Array,
    regularization: jax.Array,
    min_mass: jax.Array,
) -> GMMFit:
    k = jnp.sum(active)
    psi = regularization * jnp.sum(point_weights) / k
    limit = jnp.minimum(max_iterations, iterations)
    data_cov = _data_covariance(points, point_weights, regularization)

    def cond(carry):
        i, _, _, _, _, done = carry
        return jnp.logical_and(i < limit, jnp.logical_not(done))

    def body(carry):
        i, state, loglik, reseeded, prev_reseeded, _ = carry
        objective, log_resp, logp = _e_step(state, points, point_weights, active, psi)
        loglik = loglik.at[i].set(objective)
        prev = loglik[jnp.maximum(i - 1, 0)]
        small = jnp.abs(objective - prev) <= tol * jnp.abs(prev)
        converged = (i > 0) & (prev_reseeded == 0) & small
        done = converged | (i == limit - 1) | ~jnp.isfinite(objective)

        def advance(state: GMMState) -> tuple[GMMState, jax.Array]:
            new = _m_step(log_resp, points, point_weights, active, psi)
            new, count = _reseed(
                new, points, point_weights, active, logp, min_mass, data_cov
            )
            return new, count.astype(jnp.int32)

        def stay(state: GMMState) -> tuple[GMMState, jax.Array]:
            return state, jnp.zeros((), jnp.int32)

        state, count = jax.lax.cond(done, stay, advance, state)
        reseeded = reseeded.at[i].set(count)
        return i + 1, state, loglik, reseeded, count, done

    carry = (
        jnp.zeros((), jnp.int32),
        _mask_clusters(init, active),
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
    point_weights: jax.Array | None = None,
    max_iterations: int | jax.Array | None = None,
) -> GMMFit:
    """Fit a K-component Gaussian mixture to points (M, D) by EM.

    Warm-starts from `init` when given (K is then init's), else starts from k-means++
    centres drawn with `key` (default PRNGKey(0)). Stops after `iterations` E-steps or
    once the objective changes by at most tol * |objective| (not right after a re-seed).

    `point_weights` (M,), each 0 or 1, mark padding: points of weight 0 are ignored, so
    padding the data to a fixed size (valid points first) gives the fit of the valid
    points alone while compiling once per (M, D, K). `max_iterations` (may vary between
    calls without recompiling) stops EM earlier than `iterations` (the static length of
    `loglik`). Clusters of an `init` with weight 0 stay inactive.
    """
    points = jnp.asarray(points, dtype=jnp.float64)
    num = points.shape[0]
    weights = (
        jnp.ones((num,), jnp.float64)
        if point_weights is None
        else jnp.asarray(point_weights, dtype=jnp.float64)
    )
    if init is None:
        if num_clusters is None:
            raise ValueError("give num_clusters or init")
        key = jax.random.PRNGKey(0) if key is None else key
        init = kmeanspp_init(key, points, num_clusters, regularization, weights)
    elif num_clusters is not None and num_clusters != init.num_clusters:
        raise ValueError(f"init has {init.num_clusters} clusters, asked for {num_clusters}")
    f64 = partial(jnp.asarray, dtype=jnp.float64)
    init = jax.tree_util.tree_map(f64, init)
    active = init.weights > 0
    limit = iterations if max_iterations is None else max_iterations
    return _em(
        points, weights, init, active, iterations, jnp.asarray(limit, jnp.int32), f64(tol),
        f64(regularization), f64(min_mass),
    )
