"""Linear-Gaussian controllers: construction, the initial holding controller, noise, files."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import visuomotor  # noqa: F401  (float64)
from visuomotor.controllers import (
    InitialControllerSettings,
    LinearGaussianController,
    initial_controller,
    smooth_noise,
)


def _random_controller(key, T=5, dU=2, dX=4):
    k1, k2, k3 = jax.random.split(key, 3)
    A = jax.random.normal(k3, (T, dU, dU))
    cov = A @ jnp.swapaxes(A, 1, 2) + 0.1 * jnp.eye(dU)
    return LinearGaussianController.from_covariance(
        jax.random.normal(k1, (T, dU, dX)), jax.random.normal(k2, (T, dU)), cov)


def test_covariance_factors_are_consistent():
    c = _random_controller(jax.random.PRNGKey(0))
    np.testing.assert_allclose(c.chol @ jnp.swapaxes(c.chol, 1, 2), c.cov, atol=1e-12)
    np.testing.assert_allclose(c.inv_cov @ c.cov, jnp.broadcast_to(jnp.eye(2), c.cov.shape),
                               atol=1e-10)
    assert (c.horizon, c.action_dim, c.state_dim) == (5, 2, 4)


def test_save_and_load_round_trip(tmp_path):
    c = _random_controller(jax.random.PRNGKey(1))
    c.save(tmp_path / "c.npz")
    d = LinearGaussianController.load(tmp_path / "c.npz")
    for name in ("K", "k", "cov", "chol", "inv_cov"):
        np.testing.assert_allclose(getattr(d, name), getattr(c, name), atol=1e-12)


def _double_integrator_rollout(ctrl, x, dt, steps):
    dU = ctrl.action_dim
    xs = [x]
    for t in range(steps):
        u = ctrl.act(t, x, jnp.zeros(dU))
        q, v = x[:dU], x[dU:2 * dU]
        x = x.at[:dU].set(q + dt * v + dt**2 * u).at[dU:2 * dU].set(v + dt * u)
        xs.append(x)
    return jnp.stack(xs)


def test_initial_controller_holds_the_start_state_on_its_model():
    x0 = jnp.array([0.3, -0.2, 0.0, 0.0, 1.5])  # 2 joints + one unactuated extra entry
    ctrl = initial_controller(x0, action_dim=2, horizon=50, dt=0.05)
    xs = _double_integrator_rollout(ctrl, x0, 0.05, 50)
    np.testing.assert_allclose(xs, jnp.broadcast_to(x0, xs.shape), atol=1e-10)
    assert bool(jnp.all(jnp.linalg.eigvalsh(ctrl.cov) > 0))


def test_initial_controller_pulls_a_perturbed_state_back():
    x0 = jnp.array([0.3, -0.2, 0.0, 0.0])
    ctrl = initial_controller(x0, 2, 200, 0.05, InitialControllerSettings(stiffness=10.0))
    xs = _double_integrator_rollout(ctrl, x0 + jnp.array([0.5, -0.5, 0.0, 0.0]), 0.05, 200)
    start, end = jnp.linalg.norm(xs[0] - x0), jnp.linalg.norm(xs[-1] - x0)
    assert end < 0.2 * start


def test_initial_controller_rejects_a_state_too_small_for_its_joints():
    with pytest.raises(ValueError, match="positions and velocities"):
        initial_controller(jnp.zeros(3), action_dim=2, horizon=5, dt=0.1)


def test_smoothed_noise_has_unit_variance_and_is_correlated_in_time():
    noise = smooth_noise(jax.random.PRNGKey(0), 400, 3, sigma=2.0)
    np.testing.assert_allclose(jnp.std(noise, axis=0), 1.0, atol=1e-12)
    lag1 = [np.corrcoef(noise[:-1, i], noise[1:, i])[0, 1] for i in range(3)]
    assert min(lag1) > 0.8
    raw = smooth_noise(jax.random.PRNGKey(0), 400, 3, sigma=0.0)
    assert abs(np.corrcoef(raw[:-1, 0], raw[1:, 0])[0, 1]) < 0.2
