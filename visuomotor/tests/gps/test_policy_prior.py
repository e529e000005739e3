"""The GMM prior of the policy's linearisation: with fewer samples than state dimensions
a step's own points cannot determine the gains; the prior pooled over all steps can."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor.gps import PolicyPrior, linearize_policy


def _linear_network(d_x=6, d_u=2, seed=0):
    rng = np.random.default_rng(seed)
    A, b = rng.normal(size=(d_u, d_x)), rng.normal(size=d_u)
    return A, b, (lambda x: jnp.einsum("ux,...x->...u", A, x) + b)


def test_the_prior_recovers_the_gains_from_too_few_samples():
    A, b, mean = _linear_network()
    rng = np.random.default_rng(1)
    history = rng.normal(size=(20, 30, 6))  # earlier samples: 20 rollouts of 30 steps
    x = jnp.asarray(rng.normal(size=(3, 30, 6)))  # this iteration: 3 samples < dX = 6
    cov = 0.1 * jnp.eye(2)

    alone = linearize_policy(x, mean(x), cov)
    prior = PolicyPrior(min_samples_per_cluster=40, seed=0)
    prior.add(history)
    prior.add(x)
    prior.fit(mean)
    pooled = linearize_policy(x, mean(x), cov, prior=prior.step_priors(x, mean(x)))

    err_alone = float(jnp.max(jnp.abs(alone.K - A)))
    err_pooled = float(jnp.max(jnp.abs(pooled.K - A)))
    assert err_alone > 0.3  # 3 points in 6-D: the gains are not determined
    assert err_pooled < 1e-3
    np.testing.assert_allclose(np.asarray(pooled.k), np.broadcast_to(b, (30, 2)), atol=1e-3)
    # the covariance is the policy's own (the network is exactly linear: no residual)
    np.testing.assert_allclose(np.asarray(pooled.cov), np.broadcast_to(cov, (30, 2, 2)),
                               atol=1e-3)


def test_the_buffer_keeps_the_most_recent_samples_and_asks_for_a_refit():
    _, _, mean = _linear_network()
    prior = PolicyPrior(max_samples=4)
    with pytest.raises(RuntimeError, match="add"):
        prior.fit(mean)
    prior.add(np.zeros((3, 5, 6)))
    prior.fit(mean, tag=1)
    assert prior.fitted_to == 1
    prior.add(np.ones((3, 5, 6)))
    assert prior.fitted_to is None  # new states: the mixture must be refitted
    assert prior._x.shape == (4, 5, 6) and np.all(prior._x[1:] == 1.0)
    with pytest.raises(ValueError, match="N, T, dX"):
        prior.add(np.zeros((5, 6)))
