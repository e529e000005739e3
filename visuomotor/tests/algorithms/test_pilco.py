"""PILCO's pieces against known answers: the GP fits a function it can represent, its
moment-matched prediction at a Gaussian input agrees with Monte Carlo, and the moments
propagated through a linear controller agree with sampling the same model."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor.baselines.pilco.gp import (
    fit_gp,
    initial_hyperparameters,
    neg_log_marginal_likelihood,
    predict,
)
from visuomotor.baselines.pilco.moment_matching import predict_moments


def _function(p):
    return np.stack([np.sin(p[:, 0]) + 0.5 * p[:, 1] * p[:, 2],
                     np.cos(p[:, 1]) - 0.3 * p[:, 0]], 1)


@pytest.fixture(scope="module")
def gp():
    """GPs on 2 outputs of 3 inputs: a smooth nonlinear map, slightly noisy."""
    rng = np.random.default_rng(0)
    p = rng.uniform(-2, 2, size=(120, 3))
    y = _function(p) + 0.05 * rng.normal(size=(120, 2))
    return fit_gp(p, y, steps=100), p, y


def test_the_fit_raises_the_marginal_likelihood_and_predicts_unseen_points(gp):
    model, p, y = gp
    start = neg_log_marginal_likelihood(initial_hyperparameters(jnp.asarray(p), jnp.asarray(y)),
                                        jnp.asarray(p), jnp.asarray(y))
    assert float(neg_log_marginal_likelihood(model.hyper, jnp.asarray(p), jnp.asarray(y))) < \
        float(start) - 100
    q = np.random.default_rng(1).uniform(-1.5, 1.5, size=(50, 3))
    truth = _function(q)
    mean, var = predict(model, jnp.asarray(q))
    assert np.sqrt(np.mean((np.asarray(mean) - truth) ** 2)) < 0.05
    assert np.all(np.asarray(var) > 0)


@pytest.mark.parametrize("spread", [0.05, 0.5])
def test_moment_matching_agrees_with_monte_carlo(gp, spread):
    model = gp[0]
    rng = np.random.default_rng(2)
    m = np.array([0.3, -0.4, 0.5])
    A = rng.normal(size=(3, 3))
    S = spread ** 2 * (A @ A.T / 3 + 0.5 * np.eye(3))
    M, V, W = (np.asarray(a) for a in predict_moments(model, jnp.asarray(m), jnp.asarray(S)))
    C = S @ W
    samples = rng.multivariate_normal(m, S, size=200_000)
    mean, var = (np.asarray(a) for a in predict(model, jnp.asarray(samples)))
    noise = np.exp(2 * np.asarray(model.hyper.log_sn))
    mc_M = mean.mean(0)
    mc_V = np.cov(mean.T) + np.diag(var.mean(0) + noise)
    mc_C = (samples - m).T @ (mean - mc_M) / len(samples)
    scale = np.sqrt(np.diag(mc_V))
    np.testing.assert_allclose(M, mc_M, atol=0.01 * scale.max())
    np.testing.assert_allclose(V, mc_V, atol=0.02 * mc_V.max(), rtol=0.02)
    np.testing.assert_allclose(C, mc_C, atol=0.02 * np.abs(mc_C).max())


def test_moments_are_differentiable(gp):
    """The policy gradient differentiates through these moments: autodiff against central
    differences (the variances' sf^2 - tr(inv_kernel Q) cancels too many digits for
    finite differences to check; the other terms are checked)."""
    model = gp[0]

    def f(m):
        M, V, C = predict_moments(model, m, 0.1 * jnp.eye(3))
        return jnp.sum(M) + jnp.sum(C) + V[0, 1]

    m = jnp.array([0.1, 0.2, 0.3])
    g = jax.grad(f)(m)
    eps = 1e-4
    fd = [(f(m + eps * e) - f(m - eps * e)) / (2 * eps) for e in jnp.eye(3)]
    np.testing.assert_allclose(g, fd, rtol=1e-3, atol=5e-4)


@pytest.mark.slow
def test_propagated_moments_agree_with_sampling_the_same_model():
    """A GP of a damped oscillator's changes, a linear controller with noise: the moments
    PILCO propagates over 15 steps against 20,000 rollouts that draw each change from
    the GP's predictive distribution at the sampled state."""
    from visuomotor.baselines.pilco.propagation import propagate

    rng = np.random.default_rng(3)
    A = np.array([[0.0, 0.1], [-0.1, -0.05]])
    B = np.array([[0.0], [0.1]])
    z = rng.uniform(-2, 2, size=(200, 3))
    changes = z[:, :2] @ A.T + z[:, 2:] @ B.T + 1e-3 * rng.normal(size=(200, 2))
    model = fit_gp(z, changes, steps=100)
    T = 15
    K = jnp.tile(jnp.array([[[-0.5, -0.2]]]), (T, 1, 1))
    k = jnp.full((T, 1), 0.3)
    action_cov = jnp.full((T, 1, 1), 0.04)
    m0, S0 = jnp.array([1.0, 0.0]), 0.01 * jnp.eye(2)
    means, covs = propagate(model, jnp.arange(3), K, k, action_cov, m0, S0)

    x = rng.multivariate_normal(np.asarray(m0), np.asarray(S0), size=20_000)
    for t in range(T):
        u = x @ np.asarray(K[t]).T + 0.3 + 0.2 * rng.normal(size=(len(x), 1))
        if t == T - 1:
            break
        mean, var = (np.asarray(a) for a in predict(model, jnp.asarray(np.hstack([x, u]))))
        noise = np.exp(2 * np.asarray(model.hyper.log_sn))
        x = x + mean + np.sqrt(var + noise) * rng.normal(size=x.shape)
    joint = np.hstack([x, u])
    np.testing.assert_allclose(means[-1], joint.mean(0), atol=0.01)
    np.testing.assert_allclose(covs[-1], np.cov(joint.T), atol=0.01, rtol=0.1)


@pytest.mark.slow
def test_an_iteration_pools_the_rollouts_and_lowers_the_predicted_cost():
    """PILCO on 2D insertion for 10 steps: the GP draws from every condition's
    transitions (at most gp_points of them), and each controller's optimisation lowers
    the expected cost it is judged by."""
    from visuomotor import envs
    from visuomotor.algorithms import make_algorithm
    from visuomotor.config import BaselineConfig, from_dict

    config = from_dict({
        "name": "pilco", "task": "peg2d", "task_options": {"horizon": 10},
        "algorithm": {"iterations": 1, "samples_per_condition": 2},
        "initial_controller": {"initial_variance": 0.25},
        "baseline": {"method": "pilco", "gp_points": 50, "gp_steps": 20, "policy_steps": 3}})
    task = envs.make("peg2d", horizon=10)
    algorithm = make_algorithm(config, task)
    state = algorithm.initial_state()
    metrics = algorithm.iterate(state)
    algorithm.close()
    # 4 conditions x 2 rollouts x 9 transitions = 72, capped at 50 (one condition has 18)
    assert len(state.rollouts) == 4 and metrics["gp_points"] == 50
    assert all(a < b for a, b in zip(metrics["predicted_cost"],
                                     metrics["predicted_cost_before"], strict=True))
    assert set(metrics["seconds"]) >= {"sampling", "gp", "policy", "total"}
    bad = config.replace(baseline=BaselineConfig(method="pilco", gp_exclude=[9]))
    with pytest.raises(ValueError, match="gp_exclude"):
        make_algorithm(bad, task).gp_inputs()
