"""GMM prior for the policy's linearisation (the policy counterpart of the dynamics prior).

Fitting pi(u_t | x_t) ~ N(K_t x_t + k_t, S_t) to one step's N samples is a regression of
dU outputs on dX inputs from N points, underdetermined whenever N <= dX (5 samples of
peg2d's 6-D state): the gains K_t come out arbitrary and so does the KL to the policy.
As for the dynamics, a Gaussian mixture over [x; mu_pi(x)] pooled over all steps of the
recent samples gives each step a normal-inverse-Wishart prior (the mixture moment-matched
under that step's responsibilities, `GMMPrior`'s step priors).

The network changes in every policy step, so the mixture is refitted to its current
outputs on the buffered states (`fit(policy_mean)`), not to the outputs it had when the
samples were taken.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.dynamics.prior import GMMPrior
from visuomotor.dynamics.regression import NIWPrior


class PolicyPrior:
    """A mixture over [x; mu_pi(x)] of the states of up to `max_samples` recent samples.

    Use per condition: `add(x, o)` with each new batch of states (N, T, dX) and the
    network's observations of them (N, T, dO; default o = x), `fit(mean)` after the
    network changed (mean: observations (..., dO) -> mean actions (..., dU)), then
    `step_priors(x, u)` for `linearize_policy(..., prior=...)`.
    """

    def __init__(self, max_samples: int = 20, max_clusters: int = 20,
                 min_samples_per_cluster: int = 40, strength: float = 1.0,
                 iterations: int = 100, warm_iterations: int = 2,
                 regularization: float = 1e-6, seed: int = 0) -> None:
        self.max_samples = max_samples
        self.mixture = GMMPrior(max_samples=max_samples, max_clusters=max_clusters,
                                min_samples_per_cluster=min_samples_per_cluster,
                                strength=strength, iterations=iterations,
                                warm_iterations=warm_iterations,
                                regularization=regularization, seed=seed)
        self._x: np.ndarray | None = None
        self._observations: np.ndarray | None = None
        #: A tag of the network the mixture was last fitted to (`fit(..., tag)`); None
        #: before the first fit and after new samples were added.
        self.fitted_to = None

    def add(self, x, observations=None) -> None:
        """Buffer the states x (N, T, dX) of new samples and what the network sees of them
        (N, T, dO; None: x itself); the oldest beyond `max_samples` are dropped."""
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 3:
            raise ValueError(f"expected states (N, T, dX), got shape {x.shape}")
        obs = x if observations is None else np.asarray(observations)
        if obs.shape[:2] != x.shape[:2]:
            raise ValueError(f"observations {obs.shape} and states {x.shape} differ in "
                             "samples or steps")
        self._x = x if self._x is None else np.concatenate([self._x, x])
        self._x = self._x[-self.max_samples:]
        self._observations = (obs if self._observations is None
                              else np.concatenate([self._observations, obs]))
        self._observations = self._observations[-self.max_samples:]
        self.fitted_to = None

    def fit(self, policy_mean: Callable[[jax.Array], jax.Array], tag=None) -> None:
        """Refit the mixture to [x; policy_mean(o)] over every buffered state; `tag`
        names the network (see `fitted_to`)."""
        if self._x is None:
            raise RuntimeError("PolicyPrior.add must be called before fit")
        n, horizon, _ = self._x.shape
        u = np.asarray(policy_mean(jnp.asarray(self._observations)), dtype=np.float64)
        points = np.concatenate([self._x, u], axis=-1).reshape(n * horizon, -1)
        self.mixture.fit_points(points, capacity=self.max_samples * horizon)
        self.fitted_to = tag

    def step_priors(self, x: jax.Array, u: jax.Array) -> NIWPrior:
        """The prior of every step for the points [x; u] of x (N, T, dX), u (N, T, dU):
        an `NIWPrior` batched over the T steps."""
        points = jnp.swapaxes(jnp.concatenate([x, u], axis=-1), 0, 1)
        return self.mixture.step_priors(points)
