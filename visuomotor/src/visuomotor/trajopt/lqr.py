"""Maximum-entropy LQR backward pass, optionally on the KL-augmented cost c/eta - log p_prev.

Conventions (shared by the whole `trajopt` package):

* A cost expansion (`visuomotor.costs.CostExpansion`, or any object with the fields
  l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX), luu (T, dU, dU), lux (T, dU, dX)) is
  a quadratic in *absolute* coordinates, for every step t = 0..T-1 (the last step has an
  action too):

      c_t(x, u) = l + lx.x + lu.u + 1/2 x^T lxx x + 1/2 u^T luu u + u^T lux x.

  In the joint z = [x; u] (n = dX + dU) this is l + c.z + 1/2 z^T C z with
  C = [[lxx, lux^T], [lux, luu]] (T, n, n) and c = [lx; lu] (T, n).

* The dual of  min E_p[c(tau)]  s.t.  KL(p(tau) || p_prev(tau)) <= eps  at multiplier eta
  is, after dividing the Lagrangian by eta, the maximum-entropy problem
  min_p E_p[c/eta - log p_prev(u|x)] - H(p). Its solution is
  p(u|x) = N(K x + k, Quu^-1), where Q is the (soft) cost-to-go of that *scaled* problem:
  no factor eta is put back, so the new controller's precision is Quu itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
from jax import lax

from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import LinearDynamics
from visuomotor.pytree import pytree_dataclass

if TYPE_CHECKING:  # the cost module is written separately; any object with its fields works
    from visuomotor.costs import CostExpansion
else:
    CostExpansion = Any

# Bounds of the PD repair: eta is raised by delta (1e-4, doubling) until Quu is PD everywhere,
# giving up once eta would exceed ETA_PD_LIMIT.
PD_DELTA0 = 1e-4
ETA_PD_LIMIT = 1e16


def _sym(a: jax.Array) -> jax.Array:
    return 0.5 * (a + jnp.swapaxes(a, -1, -2))


@pytree_dataclass
class QuadraticCost:
    """Per-step quadratic cost in z = [x; u]: const + c.z + 1/2 z^T C z.

    Shapes: C (T, n, n), c (T, n), const (T,), with n = dX + dU.
    """

    C: jax.Array
    c: jax.Array
    const: jax.Array


@jax.jit
def quadratic_cost(cost: CostExpansion) -> QuadraticCost:
    """Joint-coordinate form of a cost expansion (see the module docstring).

    cost: l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX), luu (T, dU, dU), lux (T, dU, dX).
    Returns C (T, n, n) (symmetrised), c (T, n), const (T,) = l.
    """
    lxx, luu, lux = jnp.asarray(cost.lxx), jnp.asarray(cost.luu), jnp.asarray(cost.lux)
    top = jnp.concatenate([lxx, jnp.swapaxes(lux, -1, -2)], axis=-1)
    bottom = jnp.concatenate([lux, luu], axis=-1)
    C = _sym(jnp.concatenate([top, bottom], axis=-2))
    c = jnp.concatenate([jnp.asarray(cost.lx), jnp.asarray(cost.lu)], axis=-1)
    return QuadraticCost(C=C, c=c, const=jnp.asarray(cost.l))


@jax.jit
def neg_log_prev(prev: LinearGaussianController) -> QuadraticCost:
    """-log p_prev(u|x) = 1/2 (u - Kx - k)^T P (u - Kx - k) + 1/2 log det(2 pi S), P = S^-1.

    prev: K (T, dU, dX), k (T, dU), inv_cov P (T, dU, dU), chol (T, dU, dU).
    Returns C (T, n, n) = [[K^T P K, -K^T P], [-P K, P]], c (T, n) = [K^T P k; -P k],
    const (T,).
    """
    K, k, P = prev.K, prev.k, _sym(prev.inv_cov)
    PK = P @ K  # (T, dU, dX)
    Pk = jnp.einsum("tij,tj->ti", P, k)
    KtPK = jnp.swapaxes(K, -1, -2) @ PK
    top = jnp.concatenate([KtPK, -jnp.swapaxes(PK, -1, -2)], axis=-1)
    bottom = jnp.concatenate([-PK, P], axis=-1)
    C = _sym(jnp.concatenate([top, bottom], axis=-2))
    c = jnp.concatenate([jnp.einsum("tji,tj->ti", K, Pk), -Pk], axis=-1)
    dU = k.shape[-1]
    logdet = 2.0 * jnp.sum(jnp.log(jnp.abs(jnp.diagonal(prev.chol, axis1=-2, axis2=-1))), -1)
    const = 0.5 * jnp.einsum("ti,ti->t", k, Pk) + 0.5 * (logdet + dU * jnp.log(2.0 * jnp.pi))
    return QuadraticCost(C=C, c=c, const=const)


@jax.jit
def augmented_cost(
    cost: QuadraticCost, prev: LinearGaussianController, eta: jax.Array,
    nu: jax.Array | None = None,
) -> QuadraticCost:
    """The scaled dual cost c/eta - log p_prev (shapes as `QuadraticCost`); eta is a scalar.

    With `nu` (T,), the weights of guided policy search's KL to the policy (whose
    -nu_t log pi term `cost` then already holds): (c - eta log p_prev) / (eta + nu_t),
    the entropy of p being counted once with the weight of both KL terms. nu = 0 gives
    back c/eta - log p_prev. Each step is then in its own units: the backward pass must
    rescale the value function between steps (`value_scale`).
    """
    kl = neg_log_prev(prev)
    if nu is None:
        return QuadraticCost(
            C=cost.C / eta + kl.C, c=cost.c / eta + kl.c, const=cost.const / eta + kl.const
        )
    scale = 1.0 / (eta + jnp.asarray(nu, cost.C.dtype))  # (T,)
    return QuadraticCost(C=(cost.C + eta * kl.C) * scale[:, None, None],
                         c=(cost.c + eta * kl.c) * scale[:, None],
                         const=(cost.const + eta * kl.const) * scale)


@jax.jit
def value_scale(eta: jax.Array, nu: jax.Array) -> jax.Array:
    """(eta + nu_{t+1}) / (eta + nu_t) for t = 0..T-1 (1 at the last step, whose next value
    is 0): what V_{t+1} is multiplied by before it enters step t's Q when every step's
    cost is divided by its own eta + nu_t (`augmented_cost`). Dividing step t of the
    Lagrangian sum_t E[c~_t] - (eta + nu_t) H_t by eta + nu_t leaves each step's
    minimiser unchanged only if the cost-to-go it sees is in the same units."""
    weight = eta + jnp.asarray(nu)
    return jnp.append(weight[1:] / weight[:-1], 1.0)


@pytree_dataclass
class BackwardResult:
    """Outcome of one backward pass.

    controller: the max-entropy LQR controller N(K x + k, Quu^-1) (NaN where `ok` is False).
    Vxx (T, dX, dX), vx (T, dX): quadratic and linear parts of the soft value function.
    ok: () bool, True when Quu was positive definite at every step.
    """

    controller: LinearGaussianController
    Vxx: jax.Array
    vx: jax.Array
    ok: jax.Array


@jax.jit
def lqr_backward(cost: QuadraticCost, dynamics: LinearDynamics,
                 next_value_scale: jax.Array | None = None) -> BackwardResult:
    """Maximum-entropy LQR on a per-step quadratic cost (no KL term; see `backward`).

    cost: C (T, n, n), c (T, n); dynamics: F (T, dX, n), f (T, dX) (noise does not change
    the controller). Q_t = C_t + F_t^T V_{t+1} F_t (symmetrised), q_t = c_t + F_t^T (V_{t+1}
    f_t + v_{t+1}), V_T = 0 (so the last step's dynamics are unused). The controller is
    K = -Quu^-1 Qux, k = -Quu^-1 qu, covariance Quu^-1, precision Quu.

    next_value_scale (T,), optional: step t's costs are in units s_t (each step's cost
    divided by its own entropy weight), so V_{t+1}, v_{t+1} are multiplied by
    next_value_scale[t] = s_{t+1} / s_t before they enter Q_t (`value_scale`; None: 1).
    """
    dX = dynamics.F.shape[1]
    n = dynamics.F.shape[2]
    dU = n - dX
    eye_u = jnp.eye(dU, dtype=cost.C.dtype)

    def step(carry, inputs):
        Vxx, vx = carry
        C, c, F, f, scale = inputs
        Vxx, vx = scale * Vxx, scale * vx
        Q = _sym(C + F.T @ Vxx @ F)
        q = c + F.T @ (Vxx @ f + vx)
        Quu, Qux, Qxx = Q[dX:, dX:], Q[dX:, :dX], Q[:dX, :dX]
        L = jnp.linalg.cholesky(Quu)
        # One solve for Quu^-1 (dU is small), reused for the gains.
        cov = _sym(jax.scipy.linalg.cho_solve((L, True), eye_u))
        K = -cov @ Qux
        k = -cov @ q[dX:]
        Vxx_new = _sym(Qxx + Qux.T @ K)
        vx_new = q[:dX] + Qux.T @ k
        ok = jnp.all(jnp.isfinite(L))
        out = (K, k, cov, Quu, Vxx_new, vx_new, ok)
        return (Vxx_new, vx_new), out

    zeros = (jnp.zeros((dX, dX), cost.C.dtype), jnp.zeros((dX,), cost.C.dtype))
    scales = (jnp.ones(cost.C.shape[0], cost.C.dtype) if next_value_scale is None
              else jnp.asarray(next_value_scale, cost.C.dtype))
    _, (K, k, cov, Quu, Vxx, vx, ok) = lax.scan(
        step, zeros, (cost.C, cost.c, dynamics.F, dynamics.f, scales), reverse=True
    )
    controller = LinearGaussianController(
        K=K, k=k, cov=cov, chol=jnp.linalg.cholesky(cov), inv_cov=Quu
    )
    all_ok = jnp.all(ok) & jnp.all(jnp.isfinite(controller.chol))
    return BackwardResult(controller=controller, Vxx=Vxx, vx=vx, ok=all_ok)


@pytree_dataclass
class DualBackwardResult:
    """`backward` outcome: the controller, the eta actually used (scalar, >= the eta asked
    for; raised where Quu was not PD), and ok (() bool: False when even eta > 1e16 failed).
    """

    controller: LinearGaussianController
    eta: jax.Array
    ok: jax.Array


@jax.jit
def backward(
    cost: QuadraticCost,
    dynamics: LinearDynamics,
    prev: LinearGaussianController,
    eta: jax.Array | float,
    nu: jax.Array | None = None,
) -> DualBackwardResult:
    """Backward pass on c/eta - log p_prev, raising eta until Quu is PD at every step
    (with `nu`, on the cost of guided policy search: see `augmented_cost`).

    cost: `QuadraticCost` (C (T, n, n), c (T, n), const (T,)); dynamics F (T, dX, n), f (T, dX);
    prev: the previous controller (K (T, dU, dX), k (T, dU), inv_cov (T, dU, dU)); eta: ().
    If a pass meets a Quu that is not PD, the whole pass restarts at eta0 + delta
    (eta0 the eta asked for, delta = 1e-4, 2e-4, 4e-4, ...); once eta0 + delta > 1e16 it
    stops with ok = False (no exception: this runs under jit). Traceable, vmappable.
    """
    eta0 = jnp.asarray(eta, dtype=cost.C.dtype)

    def solve(eta_try):
        scale = None if nu is None else value_scale(eta_try, nu).astype(cost.C.dtype)
        return lqr_backward(augmented_cost(cost, prev, eta_try, nu), dynamics, scale)

    # state: (eta of the next try, delta after it, eta of the kept result, kept result);
    # the first try is eta0 itself. One traced pass serves all tries (compile time).
    def cond(state):
        eta_next, _, _, res = state
        return (~res.ok) & (eta_next <= ETA_PD_LIMIT)

    def body(state):
        eta_next, delta, _, _ = state
        res = solve(eta_next)
        return eta0 + delta, 2.0 * delta, eta_next, res

    shapes = jax.eval_shape(lambda: solve(eta0))
    blank = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shapes)
    init = (eta0, jnp.asarray(PD_DELTA0, eta0.dtype), eta0, blank)
    _, _, eta_used, res = lax.while_loop(cond, body, init)
    return DualBackwardResult(controller=res.controller, eta=eta_used, ok=res.ok)
