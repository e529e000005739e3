"""The Gaussian network policy: supervised training on precision-weighted controller
targets, its closed-form covariance, normalisation and checkpoints."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from visuomotor.policy import (
    GaussianPolicy,
    TrainingSettings,
    covariance_from_precisions,
    dataset_loss,
    fit,
    weighted_loss,
)


def _pairs(m=200, d_obs=4, d_act=2, seed=0):
    """Observations far from zero mean and unit scale, noisy linear targets, random
    precisions (each a different full matrix)."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(m, d_obs)) * 3.0 + 1.0
    targets = (obs @ rng.normal(size=(d_act, d_obs)).T + rng.normal(size=d_act)
               + 0.3 * rng.normal(size=(m, d_act)))
    factors = rng.normal(size=(m, d_act, d_act))
    precisions = factors @ factors.transpose(0, 2, 1) + 0.1 * np.eye(d_act)
    return obs, targets, precisions


def _closed_form_optimum(obs, targets, precisions):
    """min over (A, b) of mean 1/2 (A o + b - u*)^T W (A o + b - u*): weighted least
    squares, solved by its normal equations in float64."""
    m, d_act = targets.shape
    features = np.concatenate([obs, np.ones((m, 1))], axis=1)
    # Prediction = Phi_i theta with theta = vec([A b]) row by row.
    phi = np.einsum("ij,mk->mijk", np.eye(d_act), features).reshape(m, d_act, -1)
    hessian = np.einsum("mai,mab,mbj->ij", phi, precisions, phi)
    gradient = np.einsum("mai,mab,mb->i", phi, precisions, targets)
    residual = np.einsum("mai,i->ma", phi, np.linalg.solve(hessian, gradient)) - targets
    return 0.5 * np.mean(np.einsum("ma,mab,mb->m", residual, precisions, residual))


def test_supervised_step_reaches_the_closed_form_optimum_of_a_linear_policy():
    obs, targets, precisions = _pairs()
    policy = GaussianPolicy.mlp(4, 2, hidden=(), seed=0)  # linear: no hidden layer
    optimum = _closed_form_optimum(obs, targets, precisions)
    losses = fit(policy, obs, targets, precisions,
                 TrainingSettings(steps=3000, batch_size=None, learning_rate=1e-2,
                                  weight_decay=0.0))
    final = float(weighted_loss(policy, jnp.asarray(obs), jnp.asarray(targets),
                                jnp.asarray(precisions)))
    assert losses[0] > 10 * optimum  # it had somewhere to go
    assert final >= optimum * (1 - 1e-5)  # nothing beats the optimum (float32 aside)
    assert final <= optimum * (1 + 1e-4)


def test_the_loss_over_a_dataset_in_batches_is_the_loss_over_all_pairs():
    obs, targets, precisions = _pairs()
    policy = GaussianPolicy.mlp(4, 2, hidden=(8,), seed=1)
    whole = float(weighted_loss(policy, jnp.asarray(obs), jnp.asarray(targets),
                                jnp.asarray(precisions)))
    assert len(obs) % 7 != 0  # a short last batch
    batched = dataset_loss(policy, jnp.asarray(obs), jnp.asarray(targets),
                           jnp.asarray(precisions), batch=7)
    assert batched == pytest.approx(whole, rel=1e-5)


def test_precisions_weight_the_fit():
    """Two controllers disagree on the same states: one wants (+1, +1) and is sure of its
    first action, the other wants (-1, -1) and is sure of its second. The policy takes
    each action from the one that is sure: the precision-weighted mean, (100 - 0.01) /
    100.01 = 0.9998 and its negative."""
    obs = np.random.default_rng(1).normal(size=(100, 3))
    obs = np.concatenate([obs, obs])
    targets = np.concatenate([np.ones((100, 2)), -np.ones((100, 2))])
    precisions = np.concatenate([np.broadcast_to(np.diag([100.0, 0.01]), (100, 2, 2)),
                                 np.broadcast_to(np.diag([0.01, 100.0]), (100, 2, 2))])
    policy = GaussianPolicy.mlp(3, 2, hidden=(), seed=0)
    fit(policy, obs, targets, precisions,
        TrainingSettings(steps=2000, batch_size=None, learning_rate=1e-2, weight_decay=0.0))
    mean = np.asarray(policy.mean(obs))
    np.testing.assert_allclose(mean[:, 0], 0.9998, atol=2e-3)
    np.testing.assert_allclose(mean[:, 1], -0.9998, atol=2e-3)


def test_weight_decay_shrinks_the_weights():
    obs, targets, precisions = _pairs()
    norms = []
    for decay in (0.0, 1.0):
        policy = GaussianPolicy.mlp(4, 2, hidden=(16,), activation="softplus", seed=0)
        fit(policy, obs, targets, precisions, TrainingSettings(steps=500, weight_decay=decay))
        norms.append(sum(float(jnp.sum(layer.kernel.get_value() ** 2))
                         for layer in policy.network.layers))
    assert norms[1] < 0.5 * norms[0]


def test_normalisation_is_fixed_by_the_first_fit():
    obs, targets, precisions = _pairs()
    policy = GaussianPolicy.mlp(4, 2, seed=0)
    fit(policy, obs, targets, precisions, TrainingSettings(steps=10))
    np.testing.assert_allclose(policy.obs_mean.get_value(), obs.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(policy.obs_scale.get_value(), obs.std(axis=0), rtol=1e-5)
    fit(policy, obs * 10, targets, precisions, TrainingSettings(steps=10))
    np.testing.assert_allclose(policy.obs_mean.get_value(), obs.mean(axis=0), rtol=1e-5)


def test_covariance_is_the_inverse_mean_precision():
    _, _, precisions = _pairs()
    cov = np.asarray(covariance_from_precisions(precisions.reshape(20, 10, 2, 2)))
    np.testing.assert_allclose(cov, np.linalg.inv(precisions.mean(axis=0)), rtol=1e-12)
    np.testing.assert_allclose(cov, cov.T)


def test_checkpoints_round_trip_and_refuse_another_architecture(tmp_path):
    obs, targets, precisions = _pairs()
    policy = GaussianPolicy.mlp(4, 2, hidden=(40, 40), seed=3)
    fit(policy, obs, targets, precisions, TrainingSettings(steps=50))
    policy.cov.set_value(covariance_from_precisions(precisions))
    path = tmp_path / "policy.npz"
    policy.save(path)
    loaded = GaussianPolicy.load(path)
    np.testing.assert_array_equal(np.asarray(loaded.mean(obs)), np.asarray(policy.mean(obs)))
    np.testing.assert_array_equal(np.asarray(loaded.cov.get_value()),
                                  np.asarray(policy.cov.get_value()))
    other = GaussianPolicy.mlp(4, 2, hidden=(8,), seed=0)
    with pytest.raises(ValueError, match="same network"):
        other.load_state(path)


def test_mismatched_training_data_is_refused():
    obs, targets, precisions = _pairs()
    with pytest.raises(ValueError, match="one of each per pair"):
        fit(GaussianPolicy.mlp(4, 2), obs, targets[:-1], precisions)
