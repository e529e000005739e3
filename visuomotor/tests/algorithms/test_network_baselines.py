"""CEM and RWR on a network policy: their updates on problems with known answers, and
each learner on the octopus."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from visuomotor.baselines.network_updates import (
    candidate_parameters,
    elite_gaussian,
    flat_parameters,
    set_flat_parameters,
    weighted_regression,
)
from visuomotor.policy import GaussianPolicy, TrainingSettings


def test_cem_in_parameter_space_finds_the_bottom_of_a_quadratic_bowl():
    bottom = np.array([1.5, -2.0, 0.5, 3.0])
    mean, std = np.zeros(4), np.full(4, 2.0)
    key = jax.random.PRNGKey(0)
    for _ in range(40):
        key, sub = jax.random.split(key)
        candidates = candidate_parameters(sub, mean, std, 30)
        costs = np.sum((candidates - bottom) ** 2, axis=1)
        mean, std = elite_gaussian(candidates, costs, 0.2, extra_std=0.05)
    np.testing.assert_allclose(mean, bottom, atol=0.1)
    assert np.all(std < 0.1)  # the extra spread alone is 0.05


def test_elite_gaussian_keeps_the_cheapest_and_widens_by_the_extra_spread():
    candidates = np.array([[0.0], [10.0], [2.0], [4.0], [100.0]])
    costs = np.array([0.0, 5.0, 1.0, 2.0, 9.0])
    mean, std = elite_gaussian(candidates, costs, 0.4, extra_std=3.0)  # 2 elites: 0 and 2
    np.testing.assert_allclose(mean, [1.0])
    np.testing.assert_allclose(std, [np.sqrt(1.0 + 9.0)])
    with pytest.raises(ValueError, match="elite_fraction"):
        elite_gaussian(candidates, costs, 0.0, 0.0)


def test_flat_parameters_round_trip():
    policy = GaussianPolicy.mlp(3, 2, (5,), seed=1)
    flat, unravel = flat_parameters(policy)
    assert flat.shape == (3 * 5 + 5 + 5 * 2 + 2,)
    set_flat_parameters(policy, flat + 1.0, unravel)
    np.testing.assert_allclose(flat_parameters(policy)[0], flat + 1.0, rtol=1e-6)


def test_weighted_regression_follows_the_weighted_samples():
    """Half the pairs act u = A o + noise, half u = B o; weights on the first half only:
    the linear network becomes A and its covariance the noise's."""
    rng = np.random.default_rng(0)
    A, B = np.array([[1.0, -2.0, 0.5]]), np.array([[-3.0, 0.0, 1.0]])
    o = rng.normal(size=(4000, 3))
    noise = 0.3 * rng.normal(size=(4000, 1))
    u = np.where(np.arange(4000)[:, None] < 2000, o @ A.T, o @ B.T) + noise
    w = (np.arange(4000) < 2000).astype(float)
    policy = GaussianPolicy.mlp(3, 1, (), seed=0)
    settings = TrainingSettings(steps=3000, batch_size=None, learning_rate=1e-2,
                                weight_decay=0.0)
    effective = weighted_regression(policy, o, u, w, settings, ridge=0.0, min_variance=0.0)
    assert effective == pytest.approx(2000)
    probe = rng.normal(size=(50, 3))
    np.testing.assert_allclose(np.asarray(policy.mean(probe)), probe @ A.T, atol=0.02)
    np.testing.assert_allclose(np.asarray(policy.cov.get_value()), [[0.09]], rtol=0.1)
    with pytest.raises(ValueError, match="non-negative"):
        weighted_regression(policy, o, u, -w, settings)


def _octopus(method: str, *, horizon: int, iterations: int, samples: int, gps: dict):
    """`method` on a network of the octopus from rest, relaxed, without a prior."""
    from visuomotor.config import from_dict

    return from_dict({
        "name": method, "task": "octopus", "task_options": {"horizon": horizon},
        "algorithm": {"iterations": iterations, "samples_per_condition": samples},
        "dynamics": {"prior": "none"},
        "initial_controller": {"stiffness": 0.0, "initial_variance": 0.1,
                               "hold_torque": False},
        "gps": gps, "baseline": {"method": method, "policy": "network"}})


@pytest.mark.parametrize("method", ["cem", "rwr"])
@pytest.mark.slow
def test_each_network_method_lowers_the_octopus_cost(method, tmp_path):
    from visuomotor.train import train

    config = _octopus(method, horizon=20, iterations=5, samples=10,
                      gps={"hidden": [20], "activation": "softplus", "train_steps": 300})
    run = train(config, tmp_path, progress=False, video=False)
    metrics = run.metrics()
    assert [m["samples_per_condition"] for m in metrics] == [10, 20, 30, 40, 50]
    assert np.mean(metrics[-1]["cost"]) < np.mean(metrics[0]["cost"])
    assert len(metrics[-1]["policy_distance"]) == 2  # the network alone, both conditions
    assert len(metrics[-1]["policy_test_distance"]) == 2
    assert (run.path / "policy.npz").exists()


def test_network_search_refuses_what_it_cannot_do():
    from visuomotor import envs
    from visuomotor.algorithms import make_algorithm
    from visuomotor.config import ConfigError, from_dict

    task = envs.make("octopus", horizon=5)

    def config(**baseline_and_rest):
        sampling = baseline_and_rest.pop("sampling", {})
        return from_dict({"name": "x", "task": "octopus", "sampling": sampling,
                          "baseline": {"policy": "network", **baseline_and_rest}})

    with pytest.raises(ValueError, match="for cem and rwr"):
        make_algorithm(config(method="reps"), task)
    with pytest.raises(ValueError, match="samples in this process"):
        make_algorithm(config(method="cem", sampling={"workers": 2}), task)
    with pytest.raises(ConfigError, match=r"baseline\.policy = 'both' is not a choice "
                                          r"here\. Fix: use one of 'controller', 'network'"):
        config(method="cem", policy="both")


@pytest.mark.parametrize("method", ["cem", "rwr"])
def test_a_network_shown_the_target_acts_differently_at_each_target(method):
    """`gps.network = 'state_and_target'` (the octopus rows of the comparison): the
    network imitates both conditions' controllers from x and the target, so at one state
    it acts differently for the two targets; a blind network cannot."""
    from visuomotor import envs
    from visuomotor.algorithms import make_algorithm

    task = envs.make("octopus", horizon=5)
    config = _octopus(method, horizon=5, iterations=2, samples=3,
                      gps={"network": "state_and_target", "hidden": [8],
                           "activation": "softplus", "train_steps": 20})
    algorithm = make_algorithm(config, task)
    state = algorithm.initial_state()
    for _ in range(2):  # iteration 0 imitates the controllers, iteration 1 is the method's
        algorithm.iterate(state)
    assert state.iteration == 2
    x = np.zeros(task.dX)
    actions = [np.asarray(state.policy.mean(np.concatenate([x, task.target(c)])[None]))
               for c in (0, 1)]
    assert state.policy.mean(np.zeros((1, task.dX + 3))).shape == (1, task.dU)
    assert np.abs(actions[0] - actions[1]).max() > 1e-4
