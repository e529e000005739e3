"""Step-size adaptation: predicted vs actual improvement under Laplace cost estimates.

epsilon = kl_step * step_mult * T; after each iteration (authors' code, `_stepadjust`):

    previous  = E[c] of the previous controller under the previous dynamics and cost
    predicted = E[c] of the new controller under the previous dynamics and cost
    actual    = E[c] of the new controller under the current (refitted) dynamics and cost
    predicted_impr = previous - predicted,   actual_impr = previous - actual
    new_mult  = predicted_impr / (2 max(1e-4, predicted_impr - actual_impr)), clipped [0.1, 5]
    step_mult = clip(step_mult * new_mult, min_mult, max_mult)

Each E[c] is the second-order (Laplace) estimate of the quadratic cost expansion under the
forward-pass Gaussian of the controller on the given dynamics. BADMM's rule
(`badmm_improvement`) adds its penalty sum_t nu_t KL_t(p || pi) to each estimate.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import InitialState, LinearDynamics
from visuomotor.pytree import pytree_dataclass
from visuomotor.trajopt.forward import forward
from visuomotor.trajopt.kl import controller_kl_per_step
from visuomotor.trajopt.lqr import quadratic_cost

if TYPE_CHECKING:
    from visuomotor.costs import CostExpansion
else:
    CostExpansion = Any

NEW_MULT_MIN = 0.1
NEW_MULT_MAX = 5.0
# Defaults of the authors' code for the overall multiplier bounds (hyperparameters).
MIN_STEP_MULT = 0.01
MAX_STEP_MULT = 10.0


@jax.jit
def expected_cost_under_gaussian(cost: CostExpansion, mu: jax.Array, sigma: jax.Array) -> jax.Array:
    """E[c_t] for [x_t; u_t] ~ N(mu_t, sigma_t): l + c.mu + 1/2 mu^T C mu + 1/2 tr(C sigma).

    cost: a `CostExpansion` (see `visuomotor.trajopt.lqr`); mu (T, n), sigma (T, n, n).
    Exact for the quadratic expansion. Returns (T,).
    """
    q = quadratic_cost(cost)
    return (
        q.const
        + jnp.einsum("ti,ti->t", q.c, mu)
        + 0.5 * jnp.einsum("ti,tij,tj->t", mu, q.C, mu)
        + 0.5 * jnp.einsum("tij,tji->t", q.C, sigma)
    )


@jax.jit
def expected_cost(
    cost: CostExpansion,
    dynamics: LinearDynamics,
    initial: InitialState,
    controller: LinearGaussianController,
) -> jax.Array:
    """Laplace estimate of the per-step cost of `controller` on (dynamics, initial): (T,)."""
    marg = forward(controller, dynamics, initial)
    return expected_cost_under_gaussian(cost, marg.mu, marg.sigma)


@pytree_dataclass
class Improvement:
    """Summed Laplace estimates (all ()): previous, predicted, actual costs and
    predicted_impr = previous - predicted, actual_impr = previous - actual."""

    previous: jax.Array
    predicted: jax.Array
    actual: jax.Array
    predicted_impr: jax.Array
    actual_impr: jax.Array

    @classmethod
    def of(cls, previous: jax.Array, predicted: jax.Array, actual: jax.Array) -> Improvement:
        return cls(previous=previous, predicted=predicted, actual=actual,
                   predicted_impr=previous - predicted, actual_impr=previous - actual)


@jax.jit
def improvement(
    prev_controller: LinearGaussianController,
    new_controller: LinearGaussianController,
    prev_cost: CostExpansion,
    prev_dynamics: LinearDynamics,
    prev_initial: InitialState,
    cur_cost: CostExpansion,
    cur_dynamics: LinearDynamics,
    cur_initial: InitialState,
    actual_controller: LinearGaussianController | None = None,
) -> Improvement:
    """Predicted and actual improvement of `new_controller` over `prev_controller`.

    prev_*: the cost expansion, dynamics and initial state fitted from the samples of
    `prev_controller` (those `new_controller` was optimised on); cur_*: those fitted from
    the samples of `new_controller`. Shapes as in `expected_cost`. One compiled program
    (the three forward passes, not three dispatches).

    `actual_controller` (default `new_controller`) is the one whose cost under the
    current fit counts as the actual outcome: mirror-descent GPS passes the network's
    new linearisation, its previous one as `prev_controller` (the network, not the
    controller, is what the step is meant to improve).
    """
    actual_controller = new_controller if actual_controller is None else actual_controller
    return Improvement.of(
        _estimate(prev_cost, prev_dynamics, prev_initial, prev_controller),
        _estimate(prev_cost, prev_dynamics, prev_initial, new_controller),
        _estimate(cur_cost, cur_dynamics, cur_initial, actual_controller))


def _estimate(cost, dynamics, initial, controller, linear_policy=None, nu=None) -> jax.Array:
    """The summed Laplace estimate of `controller`'s cost on (dynamics, initial), plus
    BADMM's penalty where `linear_policy` is given: one forward pass for both."""
    marg = forward(controller, dynamics, initial)
    total = jnp.sum(expected_cost_under_gaussian(cost, marg.mu, marg.sigma))
    if linear_policy is not None:
        total = total + _penalty(controller, linear_policy, nu, marg)
    return total


def _penalty(controller, linear_policy, nu, marg) -> jax.Array:
    return jnp.sum(nu * controller_kl_per_step(controller, linear_policy, marg.mu, marg.sigma))


@jax.jit
def policy_penalty(
    dynamics: LinearDynamics,
    initial: InitialState,
    controller: LinearGaussianController,
    linear_policy: LinearGaussianController,
    nu: jax.Array,
) -> jax.Array:
    """BADMM's penalty sum_t nu_t KL_t(controller || linear_policy), under the forward-pass
    marginals of `controller` on (dynamics, initial); nu (T,). Returns ()."""
    return _penalty(controller, linear_policy, nu, forward(controller, dynamics, initial))


@jax.jit
def badmm_improvement(
    prev_controller: LinearGaussianController,
    new_controller: LinearGaussianController,
    prev_cost: CostExpansion,
    prev_dynamics: LinearDynamics,
    prev_initial: InitialState,
    cur_cost: CostExpansion,
    cur_dynamics: LinearDynamics,
    cur_initial: InitialState,
    prev_policy: LinearGaussianController,
    cur_policy: LinearGaussianController,
    nu: jax.Array,
) -> Improvement:
    """`improvement` of the objective BADMM's trajectory step minimises: each estimate
    also counts the penalty sum_t nu_t KL_t(p || pi) (`policy_penalty`, from the same
    forward pass as the cost), pi the network
    linearised as the step saw it (`prev_policy`, around the previous samples; for the
    actual outcome `cur_policy`, around the new ones). As the authors' code: a step
    that moves a controller toward the network is an improvement, not a failure."""
    return Improvement.of(
        _estimate(prev_cost, prev_dynamics, prev_initial, prev_controller, prev_policy, nu),
        _estimate(prev_cost, prev_dynamics, prev_initial, new_controller, prev_policy, nu),
        _estimate(cur_cost, cur_dynamics, cur_initial, new_controller, cur_policy, nu))


def new_step_mult(
    predicted_impr: jax.Array | float,
    actual_impr: jax.Array | float,
    step_mult: jax.Array | float,
    min_mult: float = MIN_STEP_MULT,
    max_mult: float = MAX_STEP_MULT,
) -> jax.Array:
    """The next step multiplier (all scalars, ()):

    new_mult = predicted_impr / (2 max(1e-4, predicted_impr - actual_impr)), clipped to
    [0.1, 5]; returns clip(step_mult * new_mult, min_mult, max_mult).
    """
    predicted_impr = jnp.asarray(predicted_impr, jnp.float64)
    actual_impr = jnp.asarray(actual_impr, jnp.float64)
    ratio = predicted_impr / (2.0 * jnp.maximum(1e-4, predicted_impr - actual_impr))
    ratio = jnp.clip(ratio, NEW_MULT_MIN, NEW_MULT_MAX)
    return jnp.clip(step_mult * ratio, min_mult, max_mult)
