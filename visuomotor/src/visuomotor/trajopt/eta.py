"""Dual search on eta: LQR under the bound KL(p(tau) || p_prev(tau)) <= epsilon.

One round = backward pass at eta (raising eta where Quu is not PD), forward pass, KL under
the new marginals. The bracket starts at [1e-8, 1e16] and moves geometrically, as in the
authors' code:

    |KL - eps| <= 0.1 eps              -> converged, stop
    KL < eps  (eta too large)          -> max = eta, eta = max(sqrt(min * max), 0.1 * max)
    KL > eps  (eta too small)          -> min = eta, eta = min(sqrt(min * max), 10 * min)

at most 50 rounds. Two additions, both stops the authors' loop would only reach by running
out of rounds: when KL < eps while eta sits on the lower bound (max <= 1e-8 * (1 + 1e-3)),
the constraint is inactive and the (practically unconstrained) controller there is
returned with converged = inactive = True; when no eta <= 1e16 makes Quu PD, the search
stops with failed = True (`optimize` then raises `TrajOptError` unless check=False).

The whole search is one `lax.while_loop` under `jit`, so it also runs under `vmap`
(`optimize_batch`, one problem per condition). Measured at T=100, dX=26, dU=7 on a shared
2-core CPU: a round (backward + forward + KL) takes ~3 ms; the while_loop is as fast as a
Python loop around the jitted passes (15 vs 17 ms for 5 rounds) and needs no host sync;
vmap over 4 conditions saves ~10% against 4 sequential calls (56 vs 63 ms) on that CPU, and
should pay more where there are more cores or an accelerator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
from jax import lax

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import InitialState, LinearDynamics
from visuomotor.pytree import pytree_dataclass
from visuomotor.trajopt.forward import forward
from visuomotor.trajopt.kl import trajectory_kl
from visuomotor.trajopt.lqr import QuadraticCost, backward, quadratic_cost

if TYPE_CHECKING:
    from visuomotor.costs import CostExpansion
else:
    CostExpansion = Any

ETA_MIN = 1e-8
ETA_MAX = 1e16
MAX_ROUNDS = 50
KL_TOLERANCE = 0.1  # relative: |KL - eps| <= 0.1 eps
_FLOOR_RTOL = 1e-3  # the lower bound counts as reached within this relative distance


class TrajOptError(RuntimeError):
    """No eta <= 1e16 gives a positive-definite Quu (check the dynamics and cost)."""


@pytree_dataclass
class TrajOptResult:
    """Outcome of the eta search.

    controller: the new controller (K (T, dU, dX), k (T, dU), cov/chol/inv_cov (T, dU, dU)).
    eta (): the eta of that controller; kl (): its KL(p_new(tau) || p_prev(tau)).
    mu (T, dX+dU), sigma (T, dX+dU, dX+dU): its state-action marginals.
    converged (): |kl - eps| <= 0.1 eps, or the constraint is inactive.
    inactive (): kl < eps at the lower eta bound (the unconstrained optimum, eta ~ 1e-8).
    failed (): Quu was not PD even for eta > 1e16 (the other fields are then meaningless).
    rounds (): int, backward passes of the dual search (PD repairs not counted).
    """

    controller: LinearGaussianController
    eta: jax.Array
    kl: jax.Array
    mu: jax.Array
    sigma: jax.Array
    converged: jax.Array
    inactive: jax.Array
    failed: jax.Array
    rounds: jax.Array


def _search(
    cost: CostExpansion,
    dynamics: LinearDynamics,
    initial: InitialState,
    prev: LinearGaussianController,
    epsilon: jax.Array,
    eta0: jax.Array,
) -> TrajOptResult:
    return _search_quadratic(quadratic_cost(cost), dynamics, initial, prev, epsilon, eta0)


def _search_quadratic(
    qcost: QuadraticCost,
    dynamics: LinearDynamics,
    initial: InitialState,
    prev: LinearGaussianController,
    epsilon: jax.Array,
    eta0: jax.Array,
    nu: jax.Array | None = None,
) -> TrajOptResult:
    dtype = qcost.C.dtype
    epsilon = jnp.asarray(epsilon, dtype)
    eta_min, eta_max = jnp.asarray(ETA_MIN, dtype), jnp.asarray(ETA_MAX, dtype)

    def attempt(eta):
        res = backward(qcost, dynamics, prev, eta, nu)
        marg = forward(res.controller, dynamics, initial)
        kl = trajectory_kl(res.controller, prev, marg.mu, marg.sigma)
        return res, marg, kl

    def body(state):
        rounds, eta, lo, hi, *_ = state
        res, marg, kl = attempt(eta)
        eta_used = res.eta
        hit = jnp.abs(kl - epsilon) <= KL_TOLERANCE * epsilon
        below = kl < epsilon
        new_hi = jnp.where(below, eta_used, hi)
        new_lo = jnp.where(below, lo, eta_used)
        geom = jnp.sqrt(new_lo * new_hi)
        next_eta = jnp.where(
            below, jnp.maximum(geom, 0.1 * new_hi), jnp.minimum(geom, 10.0 * new_lo)
        )
        inactive = below & ~hit & (eta_used <= ETA_MIN * (1.0 + _FLOOR_RTOL))
        done = hit | inactive | ~res.ok
        out = TrajOptResult(
            controller=res.controller,
            eta=eta_used,
            kl=kl,
            mu=marg.mu,
            sigma=marg.sigma,
            converged=(hit | inactive) & res.ok,
            inactive=inactive & res.ok,
            failed=~res.ok,
            rounds=rounds + 1,
        )
        return rounds + 1, next_eta, new_lo, new_hi, done, out

    def cond(state):
        rounds, _, _, _, done, _ = state
        return (~done) & (rounds < MAX_ROUNDS)

    eta_start = jnp.clip(jnp.asarray(eta0, dtype), eta_min, eta_max)
    start = (jnp.asarray(0), eta_start, eta_min, eta_max, jnp.asarray(False))
    # The carry holds the latest round's result; zeros of its structure start it (tracing
    # `body` for its shapes only, rather than unrolling a first round, halves compile time).
    shapes = jax.eval_shape(lambda: body((*start, None))[-1])
    blank = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
    state = lax.while_loop(cond, body, (*start, blank))
    return state[-1]


_search_jit = jax.jit(_search)
_search_quadratic_jit = jax.jit(_search_quadratic)


def optimize(
    cost: CostExpansion,
    dynamics: LinearDynamics,
    initial: InitialState,
    prev: LinearGaussianController,
    epsilon: float,
    eta0: float = 1.0,
    *,
    check: bool = True,
) -> TrajOptResult:
    """LQR under KL(p(tau) || p_prev(tau)) <= epsilon, by the dual search on eta.

    cost: a `CostExpansion` (l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX),
    luu (T, dU, dU), lux (T, dU, dX)), absolute coordinates; dynamics: F (T, dX, dX+dU),
    f (T, dX), cov (T, dX, dX); initial: mean (dX,), cov (dX, dX); prev: the previous
    controller (same T, dX, dU); epsilon: the total bound (kl_step * step_mult * T);
    eta0: the previous eta (1.0 at first).

    The new controller is N(K x + k, Quu^-1) with Q the cost-to-go of c/eta - log p_prev
    (see `visuomotor.trajopt.lqr`). With check=True (needs concrete values: not under
    jit/vmap) a PD failure raises `TrajOptError`; otherwise inspect `result.failed`.
    """
    return _checked(_search_jit(cost, dynamics, initial, prev, epsilon, eta0), check)


def optimize_augmented(
    cost: QuadraticCost,
    dynamics: LinearDynamics,
    initial: InitialState,
    prev: LinearGaussianController,
    epsilon: float,
    eta0: float,
    nu: jax.Array,
    *,
    check: bool = True,
) -> TrajOptResult:
    """`optimize` for guided policy search's trajectory step: `cost` (a `QuadraticCost`)
    already holds the task cost, the dual term lambda_t^T u and nu_t times -log of the
    linearised policy; nu (T,) weighs that KL to the policy against the bound on
    KL(p || p_prev), which the eta search enforces as before (`augmented_cost`)."""
    result = _search_quadratic_jit(cost, dynamics, initial, prev, epsilon, eta0,
                                   jnp.asarray(nu, cost.C.dtype))
    return _checked(result, check)


def _checked(result: TrajOptResult, check: bool) -> TrajOptResult:
    if check and bool(result.failed):
        raise TrajOptError(
            "no eta <= 1e16 gives a positive-definite Quu; "
            "check that the dynamics and cost are reasonably well conditioned"
        )
    return result


@jax.jit
def optimize_batch(
    cost: CostExpansion,
    dynamics: LinearDynamics,
    initial: InitialState,
    prev: LinearGaussianController,
    epsilon: jax.Array,
    eta0: jax.Array,
) -> TrajOptResult:
    """`optimize` for M conditions at once (vmap of the whole search; no check).

    Every array gets a leading condition axis M: cost fields (M, T, ...), dynamics
    F (M, T, dX, n), ..., initial mean (M, dX), prev K (M, T, dU, dX), ...,
    epsilon (M,), eta0 (M,). Returns a `TrajOptResult` whose fields have a leading M.
    The batched loop runs until every condition has stopped (finished ones idle).
    """
    return jax.vmap(_search)(cost, dynamics, initial, prev, epsilon, eta0)
