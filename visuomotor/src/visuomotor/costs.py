"""Per-step costs of a trajectory and their second-order expansions.

A cost sees one trajectory (`CostInputs`: states, actions, end-effector points and their
Jacobian) and returns, for every step t = 0..T-1, the value l_t and its first and second
derivatives with respect to (x_t, u_t) (`CostExpansion`). The trajectory optimiser works
on the sum over t of these quadratic models. Every cost is separable in time: l_t depends
on (x_t, u_t) only.

All derivatives are analytic (no autodiff), so `expand` is cheap, jit-able and vmappable.
Every cost class is a pytree (its arrays and numeric parameters are leaves, its option
strings are static), so a cost can be passed as an argument of a jitted function or
vmapped over, e.g. over the targets of several task conditions.

Residual costs (`StateCost`, `EndEffectorCost`)
------------------------------------------------
With r_t the state x_t or the end-effector vector ee_t, the residual is
z_t = r_t - target and the *weighted* residual is d_t = sqrt(w) * z_t elementwise, with
w >= 0 the per-dimension weights. So |d|^2 = sum_i w_i z_i^2: the weights act inside the
norm (the same place for all penalties). With s = |d|^2 the penalties are

    'l2'  : rho(s) = a/2 s
    'l12' : rho(s) = a/2 s + b sqrt(alpha + s)
    'log' : rho(s) = a s + c log(alpha + s)

with a = `l2_weight`, b = `l1_weight`, c = `log_weight`. Note that 'log' follows the
paper's real-robot cost w_l2 d^2 + w_log log(d^2 + alpha) (no 1/2 on the square; the paper
uses w_l2 = 1e-3, w_log = 1, alpha ~ 1e-5), while 'l2' and 'l12' have 1/2 |d|^2
(the paper's simulated cost is w_p l12(p - p*), l12(z) = 1/2 |z|^2 + sqrt(alpha + |z|^2):
take weights = 1 and l2_weight = l1_weight = w_p, or weights = 1 and scale the whole
cost in a `SumCost`). The step cost is l_t = m_t rho(s_t), with m_t the time multiplier
of `ramp_weights`.

The derivatives with respect to z, with g = w * z:
    grad   = 2 rho'(s) g
    hess   = 2 rho'(s) diag(w) + 4 rho''(s) g g^T.
'l2' and 'l12' give a positive semi-definite Hessian; 'log' does not (rho'' < 0 dominates
once s > alpha): the expansion is the exact one, the trajectory optimiser copes with an
indefinite Q_uu by raising its dual variable.

`EndEffectorCost` chains through the Jacobian J_t = d ee_t / d x_t (Gauss-Newton, as
the original code): lx = J^T grad, lxx = J^T hess J; the second derivative of the forward
kinematics is neglected, so lxx is exact only where ee is affine in x.
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal

import jax
import jax.numpy as jnp

from visuomotor.pytree import pytree_dataclass

if TYPE_CHECKING:
    from visuomotor.envs import Task

Penalty = Literal["l2", "l12", "log"]
Ramp = Literal["constant", "linear", "quadratic", "final_only"]

PENALTIES: tuple[str, ...] = ("l2", "l12", "log")
RAMPS: tuple[str, ...] = ("constant", "linear", "quadratic", "final_only")


# ----------------------------------------------------------------------------- containers


@pytree_dataclass
class CostInputs:
    """What a cost sees of one trajectory.

    Shapes: x (T, dX), u (T, dU), ee (T, dE), ee_jac (T, dE, dX) with
    ee_jac[t] = d ee_t / d x_t. A task without end-effector points uses dE = 0.
    """

    x: jax.Array
    u: jax.Array
    ee: jax.Array
    ee_jac: jax.Array

    @classmethod
    def without_ee(cls, x: jax.Array, u: jax.Array) -> CostInputs:
        """Inputs with no end-effector points: ee (T, 0), ee_jac (T, 0, dX)."""
        x = jnp.asarray(x)
        u = jnp.asarray(u)
        T, dX = x.shape
        return cls(x=x, u=u, ee=jnp.zeros((T, 0), x.dtype), ee_jac=jnp.zeros((T, 0, dX), x.dtype))

    @property
    def horizon(self) -> int:
        return self.x.shape[-2]

    @property
    def state_dim(self) -> int:
        return self.x.shape[-1]

    @property
    def action_dim(self) -> int:
        return self.u.shape[-1]


@pytree_dataclass
class CostExpansion:
    """Second-order expansion of the cost around (x_t, u_t), for each step t:

    l_t(x_t + dx, u_t + du) ~ l + lx.dx + lu.du + 1/2 dx.lxx.dx + 1/2 du.luu.du + du.lux.dx

    Shapes: l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX), luu (T, dU, dU),
    lux (T, dU, dX). (Any extra leading batch axes, e.g. after vmap, are carried along.)
    """

    l: jax.Array  # noqa: E741 (the name of the expansion's value term)
    lx: jax.Array
    lu: jax.Array
    lxx: jax.Array
    luu: jax.Array
    lux: jax.Array

    @classmethod
    def zeros(cls, T: int, dX: int, dU: int, dtype=jnp.float64) -> CostExpansion:
        """The expansion of the zero cost."""
        return cls(
            l=jnp.zeros((T,), dtype),
            lx=jnp.zeros((T, dX), dtype),
            lu=jnp.zeros((T, dU), dtype),
            lxx=jnp.zeros((T, dX, dX), dtype),
            luu=jnp.zeros((T, dU, dU), dtype),
            lux=jnp.zeros((T, dU, dX), dtype),
        )

    def __add__(self, other: CostExpansion) -> CostExpansion:
        if not isinstance(other, CostExpansion):
            return NotImplemented
        return jax.tree_util.tree_map(jnp.add, self, other)

    def __radd__(self, other) -> CostExpansion:
        # lets the builtin sum(...) start from 0
        if isinstance(other, int | float) and other == 0:
            return self
        return NotImplemented

    def scale(self, w) -> CostExpansion:
        """Multiply every term by w: a scalar, or per step with shape (T,)."""
        w = jnp.asarray(w)
        if w.ndim == 0:
            return jax.tree_util.tree_map(lambda a: w * a, self)
        if w.ndim != 1 or w.shape[0] != self.l.shape[-1]:
            raise ValueError(f"scale: w must be a scalar or shape (T,), got {w.shape}")
        return CostExpansion(
            l=w * self.l,
            lx=w[:, None] * self.lx,
            lu=w[:, None] * self.lu,
            lxx=w[:, None, None] * self.lxx,
            luu=w[:, None, None] * self.luu,
            lux=w[:, None, None] * self.lux,
        )


# ----------------------------------------------------------------------------- time ramps


def ramp_weights(ramp: str, T: int, final_weight=1.0) -> jax.Array:
    """Time multipliers m_t, shape (T,), for t = 0..T-1:

    'constant'   m_t = 1
    'linear'     m_t = (t + 1) / T
    'quadratic'  m_t = ((t + 1) / T)^2
    'final_only' m_t = 0 for t < T-1, m_{T-1} = 1
    then the last step is multiplied by `final_weight`: m_{T-1} *= final_weight.
    """
    t = jnp.arange(1, T + 1, dtype=jnp.float64) / T
    if ramp == "constant":
        m = jnp.ones((T,), jnp.float64)
    elif ramp == "linear":
        m = t
    elif ramp == "quadratic":
        m = t**2
    elif ramp == "final_only":
        m = jnp.zeros((T,), jnp.float64).at[-1].set(1.0)
    else:
        raise ValueError(f"unknown ramp {ramp!r}; expected one of {RAMPS}")
    return m.at[-1].multiply(final_weight)


# ----------------------------------------------------------------------------- penalties


def penalty_terms(penalty: str, s: jax.Array, alpha, l2_weight, l1_weight, log_weight):
    """rho(s), rho'(s), rho''(s) of a penalty on the squared weighted norm s = |d|^2.

    Shapes: s (...,) -> three arrays (...,). See the module docstring for the formulas.
    """
    if penalty == "l2":
        rho = 0.5 * l2_weight * s
        d1 = jnp.full_like(s, 0.5 * l2_weight)
        d2 = jnp.zeros_like(s)
    elif penalty == "l12":
        root = jnp.sqrt(alpha + s)
        rho = 0.5 * l2_weight * s + l1_weight * root
        d1 = 0.5 * l2_weight + 0.5 * l1_weight / root
        d2 = -0.25 * l1_weight / (root * (alpha + s))
    elif penalty == "log":
        q = alpha + s
        rho = l2_weight * s + log_weight * jnp.log(q)
        d1 = l2_weight + log_weight / q
        d2 = -log_weight / q**2
    else:
        raise ValueError(f"unknown penalty {penalty!r}; expected one of {PENALTIES}")
    return rho, d1, d2


def residual_penalty(
    penalty: str,
    z: jax.Array,
    w: jax.Array,
    *,
    alpha=1e-5,
    l2_weight=1.0,
    l1_weight=1.0,
    log_weight=1.0,
):
    """Value, gradient and Hessian of rho(|sqrt(w) z|^2) with respect to z.

    Shapes: z (T, dZ), w (dZ,) or (T, dZ) -> (T,), (T, dZ), (T, dZ, dZ).
    """
    g = w * z
    s = jnp.sum(g * z, axis=-1)
    rho, d1, d2 = penalty_terms(penalty, s, alpha, l2_weight, l1_weight, log_weight)
    grad = 2.0 * d1[:, None] * g
    w_diag = jnp.broadcast_to(w, z.shape)
    hess = 2.0 * d1[:, None, None] * (w_diag[:, :, None] * jnp.eye(z.shape[-1], dtype=z.dtype))
    hess = hess + 4.0 * d2[:, None, None] * (g[:, :, None] * g[:, None, :])
    return rho, grad, hess


# ----------------------------------------------------------------------------- cost classes


def _cost_pytree(*meta: str):
    """Frozen dataclass (identity-hashed) registered as a pytree with `meta` static fields."""

    def wrap(cls):
        cls = dataclasses.dataclass(frozen=True, eq=False)(cls)
        data = [f.name for f in dataclasses.fields(cls) if f.name not in meta]
        return jax.tree_util.register_dataclass(cls, data_fields=data, meta_fields=list(meta))

    return wrap


class Cost(abc.ABC):
    """A per-step cost of a trajectory. `expand` must be a pure, jit-able function."""

    @abc.abstractmethod
    def expand(self, inputs: CostInputs) -> CostExpansion:
        """Second-order expansion of the cost around the trajectory in `inputs`."""

    def value(self, inputs: CostInputs) -> jax.Array:
        """The per-step cost l, shape (T,)."""
        return self.expand(inputs).l


@_cost_pytree()
class ActionCost(Cost):
    """l_t = 1/2 u_t^T diag(w) u_t. `weights`: a float or shape (dU,)."""

    weights: jax.Array | float = 1.0

    def expand(self, inputs: CostInputs) -> CostExpansion:
        u = inputs.u
        T, dU = u.shape
        dX = inputs.x.shape[-1]
        w = jnp.broadcast_to(jnp.asarray(self.weights, u.dtype), (dU,))
        zero = CostExpansion.zeros(T, dX, dU, u.dtype)
        return dataclasses.replace(
            zero,
            l=0.5 * jnp.sum(w * u * u, axis=-1),
            lu=w * u,
            luu=jnp.broadcast_to(jnp.diag(w), (T, dU, dU)),
        )

    def value(self, inputs: CostInputs) -> jax.Array:
        u = inputs.u
        w = jnp.broadcast_to(jnp.asarray(self.weights, u.dtype), u.shape[-1:])
        return 0.5 * jnp.sum(w * u * u, axis=-1)


@dataclasses.dataclass(frozen=True, eq=False)
class _ResidualCost(Cost):
    """Fields and machinery shared by the state and end-effector costs."""

    target: jax.Array
    weights: jax.Array | float = 1.0
    penalty: Penalty = "l2"
    alpha: float = 1e-5
    l2_weight: float = 1.0
    l1_weight: float = 1.0
    log_weight: float = 1.0
    ramp: Ramp = "constant"
    final_weight: float = 1.0

    def __post_init__(self):
        if self.penalty not in PENALTIES:
            raise ValueError(f"unknown penalty {self.penalty!r}; expected one of {PENALTIES}")
        if self.ramp not in RAMPS:
            raise ValueError(f"unknown ramp {self.ramp!r}; expected one of {RAMPS}")

    def _residual(self, r: jax.Array):
        T, dZ = r.shape
        target = jnp.asarray(self.target, r.dtype)
        if target.shape not in ((dZ,), (T, dZ)):
            raise ValueError(
                f"{type(self).__name__}: target shape {target.shape}, "
                f"expected ({dZ},) or ({T}, {dZ})"
            )
        w = jnp.asarray(self.weights, r.dtype)
        if w.shape not in ((), (dZ,)):
            raise ValueError(
                f"{type(self).__name__}: weights shape {w.shape}, expected () or ({dZ},)"
            )
        w = jnp.broadcast_to(w, (dZ,))
        rho, grad, hess = residual_penalty(
            self.penalty,
            r - target,
            w,
            alpha=self.alpha,
            l2_weight=self.l2_weight,
            l1_weight=self.l1_weight,
            log_weight=self.log_weight,
        )
        m = ramp_weights(self.ramp, T, self.final_weight).astype(r.dtype)
        return m * rho, m[:, None] * grad, m[:, None, None] * hess


@_cost_pytree("penalty", "ramp")
class StateCost(_ResidualCost):
    """Penalty on the state residual z_t = x_t - target (see the module docstring).

    target: (dX,) or (T, dX); weights: float or (dX,) (zero weights ignore a dimension).
    """


    def expand(self, inputs: CostInputs) -> CostExpansion:
        x = inputs.x
        T, dX = x.shape
        val, lx, lxx = self._residual(x)
        zero = CostExpansion.zeros(T, dX, inputs.u.shape[-1], x.dtype)
        return dataclasses.replace(zero, l=val, lx=lx, lxx=lxx)


@_cost_pytree("penalty", "ramp")
class EndEffectorCost(_ResidualCost):
    """Penalty on the end-effector residual z_t = ee_t - target, chained through ee_jac.

    target: (dE,) or (T, dE); weights: float or (dE,). Gauss-Newton: lx = J^T grad_z,
    lxx = J^T hess_z J with J = ee_jac[t] (the second derivative of ee(x) is neglected).
    """

    penalty: Penalty = "l12"  # the paper's end-effector penalty

    def expand(self, inputs: CostInputs) -> CostExpansion:
        ee, J = inputs.ee, inputs.ee_jac
        T, dE = ee.shape
        dX = inputs.x.shape[-1]
        if J.shape != (T, dE, dX):
            raise ValueError(f"EndEffectorCost: ee_jac shape {J.shape}, expected {(T, dE, dX)}")
        val, lz, lzz = self._residual(ee)
        lx = jnp.einsum("tex,te->tx", J, lz)
        lxx = jnp.einsum("tex,tef,tfy->txy", J, lzz, J)
        lxx = 0.5 * (lxx + jnp.swapaxes(lxx, -1, -2))
        zero = CostExpansion.zeros(T, dX, inputs.u.shape[-1], ee.dtype)
        return dataclasses.replace(zero, l=val, lx=lx, lxx=lxx)

    def value(self, inputs: CostInputs) -> jax.Array:
        return self._residual(inputs.ee)[0]


@_cost_pytree()
class SumCost(Cost):
    """sum_i weights[i] * costs[i]. `weights` defaults to ones."""

    costs: Sequence[Cost]
    weights: Sequence[float] | None = None

    def __post_init__(self):
        costs = tuple(self.costs)
        weights = (1.0,) * len(costs) if self.weights is None else tuple(self.weights)
        if len(weights) != len(costs):
            raise ValueError(f"SumCost: {len(costs)} costs but {len(weights)} weights")
        if not costs:
            raise ValueError("SumCost needs at least one cost")
        object.__setattr__(self, "costs", costs)
        object.__setattr__(self, "weights", weights)

    def expand(self, inputs: CostInputs) -> CostExpansion:
        total = None
        for w, c in zip(self.weights, self.costs, strict=True):
            e = c.expand(inputs).scale(w)
            total = e if total is None else total + e
        return total

    def value(self, inputs: CostInputs) -> jax.Array:
        return sum(w * c.value(inputs) for w, c in zip(self.weights, self.costs, strict=True))


__all__ = [
    "PENALTIES",
    "RAMPS",
    "ActionCost",
    "Cost",
    "CostExpansion",
    "CostInputs",
    "EndEffectorCost",
    "StateCost",
    "SumCost",
    "penalty_terms",
    "ramp_weights",
    "residual_penalty",
]


def task_cost(task: Task, condition: int) -> SumCost:
    """The task's cost for one condition: 1/2 wu |u|^2 + wp * rho(ee - target)
    (if wp > 0) + 1/2 sum_i w_i (x_i - target_i)^2 (if the task has state weights)."""
    c = task.cost
    terms = [ActionCost(weights=c.wu)]
    if c.wp > 0:
        terms.append(EndEffectorCost(target=jnp.asarray(task.target(condition)),
                                     weights=jnp.asarray(task.ee_weights()), penalty=c.penalty,
                                     alpha=c.alpha, l2_weight=c.wp * c.l2,
                                     l1_weight=c.wp * c.l1, log_weight=c.wp * c.log))
    if c.state_weights:
        terms.append(StateCost(target=jnp.asarray(c.state_target),
                               weights=jnp.asarray(c.state_weights), penalty="l2"))
    return SumCost(terms)
