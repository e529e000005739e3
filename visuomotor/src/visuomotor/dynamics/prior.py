"""GMM prior over [x_t, u_t, x_{t+1}], pooled over recent iterations (Appendix A.3).

`GMMPrior.update(x, u)` adds this iteration's trajectories to a buffer of the
`max_samples` most recent ones and refits a Gaussian mixture to all their transitions
(warm-started when the number of clusters is unchanged). For one step's points the prior
is the mixture moment-matched under the points' averaged responsibilities, with m = 1 and
n0 = (M - 2 - D) / M (M the number of points the mixture was fitted to), both scaled by
`strength`; Phi = strength * the mixture covariance.

Fixed shapes: the pooled points are padded to the buffer's capacity
max_samples * (T - 1) (padding has weight 0) and the mixture always has
K_max = max(2, max_clusters) components, those beyond the current K inactive (weight 0),
so EM, k-means++ and the per-step prior compile once per (capacity, D, K_max) and not
every time the buffer grows or K changes. Padding and inactive clusters do not change
the fit (see `gmm_em`).

Typical use per iteration: ``prior.update(x, u); dynamics = fit_dynamics(x, u, prior)``.
"""

from __future__ import annotations

import math
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.dynamics.gmm import GMMFit, GMMState, _em, kmeanspp_init, log_responsibilities
from visuomotor.dynamics.regression import NIWPrior, transition_points


@jax.jit
def _mixture_moments(
    state: GMMState, points: jax.Array, num_fitted: jax.Array, strength: jax.Array
) -> NIWPrior:
    """points (S, N, D) -> NIWPrior batched over S."""
    steps, n, dim = points.shape
    log_resp = log_responsibilities(state, points.reshape(steps * n, dim)).reshape(steps, n, -1)
    w = jnp.exp(jax.scipy.special.logsumexp(log_resp, axis=1) - math.log(n))  # (S, K)
    w = w / jnp.sum(w, axis=1, keepdims=True)
    mu0 = w @ state.means  # (S, D)
    diff = state.means[None, :, :] - mu0[:, None, :]  # (S, K, D)
    phi = jnp.einsum("sk,kde->sde", w, state.covs) + jnp.einsum("sk,skd,ske->sde", w, diff, diff)
    phi = 0.5 * (phi + jnp.swapaxes(phi, 1, 2))
    n0 = jnp.maximum((num_fitted - 2.0 - dim) / num_fitted, 0.0)
    ones = jnp.ones((steps,))
    return NIWPrior(mu0=mu0, Phi=strength * phi, m=strength * ones, n0=strength * n0 * ones)


class GMMPrior:
    """Dynamics prior from a GMM over transitions of up to `max_samples` recent trajectories.

    Implements `DynamicsPrior` (`step_prior`, and `step_priors` batched over steps).
    Number of clusters: K = max(2, min(max_clusters, floor(M / min_samples_per_cluster)))
    with M = N_kept * (T - 1) transitions. EM runs at most `iterations` iterations from a
    k-means++ start (first fit, or K changed) and at most `warm_iterations` when
    warm-started from the previous fit (None: `iterations`).
    """

    def __init__(
        self,
        max_samples: int = 20,
        max_clusters: int = 20,
        min_samples_per_cluster: int = 40,
        strength: float = 1.0,
        iterations: int = 100,
        regularization: float = 1e-6,
        seed: int = 0,
        warm_iterations: int | None = None,
    ) -> None:
        self.max_samples = max_samples
        self.max_clusters = max_clusters
        self.min_samples_per_cluster = min_samples_per_cluster
        self.strength = strength
        self.iterations = iterations
        self.warm_iterations = warm_iterations
        self.regularization = regularization
        self._key = jax.random.PRNGKey(seed)
        self._x: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self._state: GMMState | None = None  # padded to max_num_clusters
        self._gmm: GMMState | None = None  # the first num_clusters of _state (cached)
        self.num_clusters = 0
        self.last_fit: GMMFit | None = None
        self.num_points = 0

    @property
    def num_trajectories(self) -> int:
        return 0 if self._x is None else self._x.shape[0]

    @property
    def max_num_clusters(self) -> int:
        return max(2, self.max_clusters)

    @property
    def gmm(self) -> GMMState | None:
        """The fitted mixture (its K active clusters), or None before the first update."""
        if self._gmm is None and self._state is not None:
            k = self.num_clusters
            self._gmm = jax.tree_util.tree_map(lambda a: a[:k], self._state)
        return self._gmm

    def num_clusters_for(self, num_points: int) -> int:
        return max(2, min(self.max_clusters, num_points // self.min_samples_per_cluster))

    def update(self, x: jax.Array, u: jax.Array) -> GMMFit:
        """Add trajectories x (N, T, dX), u (N, T, dU) and refit the mixture."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        if x.ndim != 3 or u.ndim != 3 or x.shape[:2] != u.shape[:2]:
            raise ValueError(f"expected x (N, T, dX) and u (N, T, dU), got {x.shape} and {u.shape}")
        if self._x is None:
            self._x, self._u = x[-self.max_samples :], u[-self.max_samples :]
        else:
            self._x = np.concatenate([self._x, x])[-self.max_samples :]
            self._u = np.concatenate([self._u, u])[-self.max_samples :]
        # [x_t, u_t, x_{t+1}], step-major
        pts = np.asarray(transition_points(self._x, self._u))
        return self.fit_points(pts.reshape(-1, pts.shape[-1]),
                               capacity=self.max_samples * (self._x.shape[1] - 1))

    def fit_points(self, pts: np.ndarray, capacity: int) -> GMMFit:
        """Refit the mixture to points (M, D), padded to `capacity` rows (a fixed shape, so
        EM compiles once while the buffer fills); warm-started when K is unchanged."""
        num = pts.shape[0]
        capacity = max(num, capacity)
        points = np.zeros((capacity, pts.shape[1]))
        points[:num] = pts
        weights = np.zeros(capacity)
        weights[:num] = 1.0
        points, weights = jnp.asarray(points), jnp.asarray(weights)
        self.num_points = num
        k = self.num_clusters_for(num)
        k_max = self.max_num_clusters
        self._key, sub = jax.random.split(self._key)
        f64 = partial(jnp.asarray, dtype=jnp.float64)
        warm = self._state is not None and self.num_clusters == k
        if warm:
            init = self._state
            limit = self.iterations if self.warm_iterations is None else self.warm_iterations
        else:
            init = kmeanspp_init(sub, points, k_max, self.regularization, weights, k)
            limit = self.iterations
        active = jnp.arange(k_max) < k
        init = jax.tree_util.tree_map(f64, init)  # same signature warm or cold
        fit = _em(
            points, weights, init, active, self.iterations,
            jnp.asarray(min(limit, self.iterations), jnp.int32), f64(1e-5),
            f64(self.regularization), f64(1e-4),
        )
        self._state, self.num_clusters, self._gmm = fit.state, k, None
        self.last_fit = GMMFit(state=self.gmm, loglik=fit.loglik, reseeded=fit.reseeded)
        return self.last_fit

    def jax_step_priors(self):
        """(fn, args) with fn(points (S, N, D), *args) -> NIWPrior, for a compiled fit."""
        if self._state is None:
            raise RuntimeError("GMMPrior.update must be called before evaluating the prior")
        f64 = partial(jnp.asarray, dtype=jnp.float64)
        return _moments_of_points, (self._state, f64(self.num_points), f64(self.strength))

    def step_priors(self, points: jax.Array) -> NIWPrior:
        """points (S, N, D) = [x_t, u_t, x_{t+1}] per step -> NIWPrior batched over S."""
        _, args = self.jax_step_priors()
        return _mixture_moments(args[0], jnp.asarray(points, dtype=jnp.float64), *args[1:])

    def step_prior(self, points: jax.Array) -> NIWPrior:
        """points (N, D) of one step -> NIWPrior with mu0 (D,), Phi (D, D), scalar m, n0."""
        batched = self.step_priors(jnp.asarray(points)[None])
        return jax.tree_util.tree_map(lambda a: a[0], batched)

    eval = step_prior

    def initial_state_prior(self) -> NIWPrior:
        """NIW prior over x_0 from the buffered trajectories: their mean and diagonal
        variance (at least `regularization`) as one pseudo-sample, times `strength`."""
        if self._x is None:
            raise RuntimeError("GMMPrior.update must be called before evaluating the prior")
        x0 = self._x[:, 0]
        var = np.maximum(x0.var(axis=0), self.regularization)
        return NIWPrior.from_gaussian(jnp.asarray(x0.mean(axis=0)), jnp.diag(var), self.strength)


def _moments_of_points(
    points: jax.Array, state: GMMState, num_fitted: jax.Array, strength: jax.Array
) -> NIWPrior:
    return _mixture_moments(state, points, num_fitted, strength)
