"""How the sample-based prior methods weight their samples.

Each rule turns costs (N, T) — the cost-to-go of every sample from every step, or the
episode's total cost — into weights (N, T) whose columns sum to 1; the controller is
then refitted to the weighted samples (`weighted_fit.py`). The samples were drawn from
the current controller, so uniform weights would change nothing.

- CEM: uniform on the elite fraction of episodes by total cost (episode-based).
- RWR: exp(-temperature * c / (c_max - c_min)) per step (reward-weighted regression
  with the cost range normalised away, as in PoWER).
- REPS: exp(-c / eta_t) per step, eta_t minimising the dual of
  max E_p[-c] s.t. KL(p || uniform) <= epsilon, so the new weights move exactly epsilon
  nats from the samples' distribution (unless even the best sample alone is closer).
"""

from __future__ import annotations

import numpy as np


def cem_weights(total_costs: np.ndarray, horizon: int, elite_fraction: float) -> np.ndarray:
    """total_costs (N,) -> weights (N, T): 1/n_elite on the n_elite cheapest episodes
    (n_elite = round(elite_fraction * N), at least 1)."""
    if not 0.0 < elite_fraction <= 1.0:
        raise ValueError(f"elite_fraction = {elite_fraction}: choose a value in (0, 1]")
    n = total_costs.shape[0]
    n_elite = max(1, round(elite_fraction * n))
    elite = np.argsort(total_costs, kind="stable")[:n_elite]
    w = np.zeros(n)
    w[elite] = 1.0 / n_elite
    return np.repeat(w[:, None], horizon, axis=1)


def rwr_weights(costs: np.ndarray, temperature: float) -> np.ndarray:
    """costs (N, T) -> weights exp(-temperature (c - c_min) / (c_max - c_min)), per step."""
    if temperature <= 0:
        raise ValueError(f"temperature = {temperature}: choose a positive value")
    shifted = costs - costs.min(axis=0, keepdims=True)
    spread = shifted.max(axis=0, keepdims=True)
    w = np.exp(-temperature * shifted / np.where(spread > 0, spread, 1.0))
    return w / w.sum(axis=0, keepdims=True)


def softmin_weights(costs: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """costs (N, T), eta (T,) -> weights exp(-c / eta) normalised per step."""
    shifted = costs - costs.min(axis=0, keepdims=True)
    w = np.exp(-shifted / eta[None, :])
    return w / w.sum(axis=0, keepdims=True)


def kl_from_uniform(weights: np.ndarray) -> np.ndarray:
    """KL(w || uniform) per column of weights (N, T), in nats."""
    n = weights.shape[0]
    safe = np.where(weights > 0, weights, 1.0)
    return np.sum(np.where(weights > 0, weights * np.log(safe * n), 0.0), axis=0)


def reps_dual(eta: float, costs: np.ndarray, epsilon: float) -> float:
    """The REPS dual g(eta) = eta epsilon + eta log mean exp(-c / eta) for costs (N,)
    (minimised over eta > 0; its minimiser gives the weights exp(-c / eta))."""
    c_min = costs.min()
    return float(eta * epsilon + eta * np.log(np.mean(np.exp(-(costs - c_min) / eta))) - c_min)


def reps_temperatures(costs: np.ndarray, epsilon: float, iterations: int = 100) -> np.ndarray:
    """eta_t (T,) minimising the dual for each step's costs (N, T).

    At the minimum KL(p_eta || uniform) = epsilon, and the KL falls as eta grows, so
    each eta is found by bisection on log eta, all steps at once. When epsilon >= the
    largest possible KL (all weight on one sample, log N with distinct costs) the
    smallest eta of the bracket is returned: the best sample takes (almost) all weight.
    """
    if epsilon <= 0:
        raise ValueError(f"kl_bound = {epsilon}: choose a positive value")
    spread = np.ptp(costs, axis=0)
    scale = np.where(spread > 0, spread, 1.0)
    lo = np.log(scale * 1e-6)  # KL(lo) ~ log N: weight on the best
    hi = np.log(scale * 1e6)  # KL(hi) ~ 0: uniform
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        too_far = kl_from_uniform(softmin_weights(costs, np.exp(mid))) > epsilon
        lo = np.where(too_far, mid, lo)  # eta must grow
        hi = np.where(too_far, hi, mid)
    return np.exp(hi)


def reps_weights(costs: np.ndarray, epsilon: float) -> tuple[np.ndarray, np.ndarray]:
    """costs (N, T) -> (weights (N, T), eta (T,)) of REPS with KL bound epsilon per step."""
    eta = reps_temperatures(costs, epsilon)
    return softmin_weights(costs, eta), eta


def cost_to_go(costs: np.ndarray) -> np.ndarray:
    """Per-step costs (N, T) -> the cost from each step to the end, (N, T)."""
    return np.cumsum(costs[:, ::-1], axis=1)[:, ::-1]
