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

Inside EM, both steps work on sufficient statistics: each point's packed second moments
vec(p p^T) (upper triangle, D(D+1)/2 numbers) are formed once per fit, so the Mahalanobis
terms of the E-step and the scatter of the M-step are each one matrix product over all
points and clusters, rather than K batched products of (M, D) by (D, D). On the arm's
1,980 x 59 transitions this halves the time of an EM iteration (the products are bound by
memory traffic, not arithmetic). Points are centred on their mean first, so the
uncentred moments lose no precision that matters (see `_em`).
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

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

    state: the fitted model: after the last M-step, or, when EM converged, the model the
        last E-step evaluated (its objective is then the last finite entry of loglik).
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


def _log_gaussians(state: GMMState, points: jax.Array) -> jax.Array:
    """log N(p_i | mu_k, Sigma_k) (M, K), from the differences p_i - mu_k (exact for any
    points; EM uses the equivalent statistics form of `_e_step`)."""
    dim = points.shape[-1]
    chol = jnp.linalg.cholesky(state.covs)  # (K, D, D)
    # Invert each cluster's factor, then matmuls (far faster on CPU than a batched
    # triangular solve against all M points).
    inv_chol = inv_lower_triangular(chol)  # (K, D, D)
    diff = points[None, :, :] - state.means[:, None, :]  # (K, M, D)
    z = jnp.einsum("kmd,ked->kme", diff, inv_chol)
    maha = jnp.sum(z**2, axis=2)  # (K, M)
    logdet = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol, axis1=1, axis2=2)), axis=1)
    return (-0.5 * (maha + logdet[:, None] + dim * math.log(2.0 * math.pi))).T


def log_responsibilities(state: GMMState, points: jax.Array) -> jax.Array:
    """Posterior log-probabilities of each cluster for points (M, D) -> (M, K).

    Clusters of weight 0 (inactive padding) get -inf."""
    logn = _log_gaussians(state, points)
    logjoint = logn + jnp.log(state.weights)[None, :]
    return logjoint - jax.scipy.special.logsumexp(logjoint, axis=1, keepdims=True)


def packed_second_moments(points: jax.Array) -> jax.Array:
    """Upper triangles of p p^T, row by row, for points (M, D) -> (D(D+1)/2, M).

    Laid out feature-major, so both products of an EM iteration read it without a
    transpose; built from whole rows of points^T (static indices), which XLA copies fast."""
    rows, cols = np.triu_indices(points.shape[-1])
    by_dim = points.T  # (D, M)
    return jnp.take(by_dim, rows, axis=0) * jnp.take(by_dim, cols, axis=0)


def _packed_upper(matrices: jax.Array, off_diagonal: float = 1.0) -> jax.Array:
    """(K, D, D) -> (K, D(D+1)/2), the order of `packed_second_moments`; off-diagonal
    entries times off_diagonal (2 gives p^T A p = vec(p p^T) . packed(A) for symmetric A)."""
    rows, cols = np.triu_indices(matrices.shape[-1])  # static: jnp's would be traced
    return matrices[:, rows, cols] * np.where(rows == cols, 1.0, off_diagonal)


def _unpack_symmetric(packed: jax.Array, dim: int) -> jax.Array:
    """(K, D(D+1)/2) in the order of `packed_second_moments` -> symmetric (K, D, D)."""
    rows, cols = np.triu_indices(dim)
    upper = jnp.zeros((packed.shape[0], dim, dim), packed.dtype).at[:, rows, cols].set(packed)
    return upper + jnp.swapaxes(jnp.triu(upper, 1), 1, 2)


@pytree_dataclass
class _Statistics:
    """Responsibility-weighted sums over the points: mass (K,), first (K, D), and the
    packed second moments (D(D+1)/2, K)."""

    mass: jax.Array
    first: jax.Array
    second: jax.Array


def _e_step(
    state: GMMState, points: jax.Array, moments: jax.Array, point_weights: jax.Array,
    active: jax.Array, psi: jax.Array,
) -> tuple[jax.Array, _Statistics, jax.Array]:
    """-> penalised log-likelihood (), the statistics for the M-step, log p(p_i) (M,).

    moments = packed_second_moments(points). With P_k = Sigma_k^{-1}:
    (p - mu)^T P (p - mu) = vec(p p^T) . packed(P) - 2 p . P mu + mu . P mu.
    Points of weight 0 and inactive clusters (weight 0, mask False) do not contribute."""
    dim = points.shape[-1]
    chol = jnp.linalg.cholesky(state.covs)
    inv_chol = inv_lower_triangular(chol)
    precision = jnp.einsum("kdi,kdj->kij", inv_chol, inv_chol)  # L^-T L^-1
    p_mu = jnp.einsum("kij,kj->ki", precision, state.means)  # (K, D)
    logdet = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol, axis1=1, axis2=2)), axis=1)
    per_cluster = (jnp.log(state.weights)  # -inf for inactive clusters
                   - 0.5 * (jnp.sum(p_mu * state.means, axis=1) + logdet
                            + dim * math.log(2.0 * math.pi)))
    # the barrier keeps XLA from fusing the gather into the product (a slow loop)
    quadratic = jax.lax.optimization_barrier(_packed_upper(precision, 2.0)) @ moments  # (K, M)
    logjoint = (-0.5 * quadratic.T + points @ p_mu.T) + per_cluster[None, :]  # (M, K)
    logp = jax.scipy.special.logsumexp(logjoint, axis=1)
    trace_inv = jnp.sum(inv_chol**2, axis=(1, 2))
    objective = jnp.sum(point_weights * logp) - 0.5 * psi * jnp.sum(
        jnp.where(active, trace_inv, 0.0)
    )
    resp = jnp.exp(logjoint - logp[:, None]) * point_weights[:, None]  # (M, K)
    stats = _Statistics(mass=jnp.sum(resp, axis=0), first=resp.T @ points,
                        second=moments @ resp)
    return objective, stats, logp


def _m_step(
    stats: _Statistics, point_weights: jax.Array, active: jax.Array, psi: jax.Array
) -> GMMState:
    dim = stats.first.shape[1]
    safe = jnp.maximum(stats.mass, jnp.finfo(stats.first.dtype).tiny)
    means = stats.first / safe[:, None]
    second = _unpack_symmetric(stats.second.T, dim) / safe[:, None, None]
    covs = (second - means[:, :, None] * means[:, None, :]
            + psi * jnp.eye(dim) / safe[:, None, None])
    covs = 0.5 * (covs + jnp.swapaxes(covs, 1, 2))
    return _mask_clusters(
        GMMState(weights=stats.mass / jnp.sum(point_weights), means=means, covs=covs), active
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
    # EM is translation-equivariant (the penalty too); centring keeps the uncentred
    # second moments small, so forming covariances as E[p p^T] - mu mu^T cancels little
    centre = (point_weights @ points) / jnp.sum(point_weights)
    points = points - centre
    moments = packed_second_moments(points)
    init = GMMState(weights=init.weights, means=init.means - centre, covs=init.covs)

    def cond(carry):
        i, _, _, _, _, done = carry
        return jnp.logical_and(i < limit, jnp.logical_not(done))

    def body(carry):
        i, state, loglik, reseeded, prev_reseeded, _ = carry
        objective, stats, logp = _e_step(state, points, moments, point_weights, active, psi)
        loglik = loglik.at[i].set(objective)
        prev = loglik[jnp.maximum(i - 1, 0)]
        small = jnp.abs(objective - prev) <= tol * jnp.abs(prev)
        converged = (i > 0) & (prev_reseeded == 0) & small
        # at the iteration limit the M-step still runs: its model is the best one known
        stop = converged | ~jnp.isfinite(objective)
        done = stop | (i == limit - 1)

        def advance(state: GMMState) -> tuple[GMMState, jax.Array]:
            new = _m_step(stats, point_weights, active, psi)
            new, count = _reseed(
                new, points, point_weights, active, logp, min_mass, data_cov
            )
            return new, count.astype(jnp.int32)

        def stay(state: GMMState) -> tuple[GMMState, jax.Array]:
            return state, jnp.zeros((), jnp.int32)

        state, count = jax.lax.cond(stop, stay, advance, state)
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
    state = _mask_clusters(GMMState(weights=state.weights, means=state.means + centre,
                                    covs=state.covs), active)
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
    centres drawn with `key` (default PRNGKey(0)). Runs at most `iterations` iterations
    (E-step, M-step) and stops early once the objective changes by at most
    tol * |objective| (not right after a re-seed).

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
