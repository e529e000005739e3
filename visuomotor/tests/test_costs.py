"""Costs: analytic expansions against finite differences, autodiff and closed forms."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import visuomotor  # noqa: F401  (enables float64)
from visuomotor.costs import (
    ActionCost,
    CostExpansion,
    CostInputs,
    EndEffectorCost,
    StateCost,
    SumCost,
    ramp_weights,
    residual_penalty,
)

T, DX, DU, P = 6, 4, 3, 2
DE = 3 * P
FIELDS = ("l", "lx", "lu", "lxx", "luu", "lux")
PENALTY_KW = {"alpha": 1e-2, "l2_weight": 0.7, "l1_weight": 1.3, "log_weight": 0.9}


# ----------------------------------------------------------------------------- fixtures


def _rng(seed=0):
    return np.random.default_rng(seed)


RNG = _rng()
A_FK = RNG.normal(size=(DE, DX))
B_FK = RNG.normal(size=(DE, DX)) * 0.5
C_FK = RNG.normal(size=(DE,))


def fk(x):
    """Toy nonlinear forward kinematics, (..., dX) -> (..., dE)."""
    return jnp.sin(x @ A_FK.T) + 0.5 * (x @ B_FK.T) ** 2 + C_FK


def fk_jac(x):
    """Analytic Jacobian of `fk`, (T, dX) -> (T, dE, dX)."""
    return jnp.cos(x @ A_FK.T)[:, :, None] * A_FK + (x @ B_FK.T)[:, :, None] * B_FK


def fk_hess(x):
    """Analytic second derivatives of `fk`, (T, dX) -> (T, dE, dX, dX)."""
    a = -jnp.sin(x @ A_FK.T)[:, :, None, None] * (A_FK[:, :, None] * A_FK[:, None, :])
    return a + (B_FK[:, :, None] * B_FK[:, None, :])[None]


def make_inputs(x, u):
    return CostInputs(x=x, u=u, ee=fk(x), ee_jac=fk_jac(x))


def trajectory(seed=1, scale=1.0):
    rng = _rng(seed)
    return jnp.asarray(rng.normal(size=(T, DX)) * scale), jnp.asarray(rng.normal(size=(T, DU)))


def ee_target():
    return jnp.asarray(_rng(7).normal(size=(DE,)))


def all_costs():
    """A representative set of costs, by name."""
    x_tgt = jnp.asarray(_rng(3).normal(size=(DX,)))
    w_x = jnp.asarray([1.0, 0.5, 2.0, 0.0])
    w_e = jnp.asarray(_rng(4).uniform(0.2, 2.0, size=(DE,)))
    costs = {
        "action": ActionCost(jnp.asarray([1e-2, 0.3, 2.0])),
        "action_scalar": ActionCost(0.5),
    }
    for pen in ("l2", "l12", "log"):
        costs[f"state_{pen}"] = StateCost(
            x_tgt, w_x, penalty=pen, ramp="linear", final_weight=3.0, **PENALTY_KW
        )
        costs[f"ee_{pen}"] = EndEffectorCost(
            ee_target(), w_e, penalty=pen, ramp="quadratic", final_weight=5.0, **PENALTY_KW
        )
    costs["sum"] = SumCost(
        [costs["action"], costs["state_l2"], costs["ee_l12"], costs["ee_log"]],
        [1.0, 0.5, 2.0, 0.1],
    )
    return costs


COSTS = all_costs()


def rho_ref(penalty, z, w, alpha, l2_weight, l1_weight, log_weight):
    """Independent scalar formula of a penalty on one residual z (dZ,)."""
    s = jnp.sum(w * z * z)
    if penalty == "l2":
        return 0.5 * l2_weight * s
    if penalty == "l12":
        return 0.5 * l2_weight * s + l1_weight * jnp.sqrt(alpha + s)
    return l2_weight * s + log_weight * jnp.log(alpha + s)


# ----------------------------------------------------------------------------- FD helpers


def fd_expansion(step_cost, x, u, h1=1e-6, h2=1e-4):
    """Central finite differences of a per-step cost l(x, u) -> (T,), separable in t.

    Perturbing coordinate i at every step at once is valid because l_t depends on
    (x_t, u_t) only (checked by test_costs_are_separable_in_time).
    """
    xu = jnp.concatenate([x, u], axis=1)
    n = xu.shape[1]
    step_cost = jax.jit(step_cost)

    def f(z):
        return np.asarray(step_cost(z[:, :DX], z[:, DX:]))

    def e(i, h):
        return jnp.zeros_like(xu).at[:, i].set(h)

    grad = np.stack([(f(xu + e(i, h1)) - f(xu - e(i, h1))) / (2 * h1) for i in range(n)], -1)
    hess = np.zeros((x.shape[0], n, n))
    for i in range(n):
        for j in range(n):
            ei, ej = e(i, h2), e(j, h2)
            hess[:, i, j] = (
                f(xu + ei + ej) - f(xu + ei - ej) - f(xu - ei + ej) + f(xu - ei - ej)
            ) / (4 * h2 * h2)
    return grad, hess


def fd_of_gradient(grad_fn, x, u, h=1e-6):
    """Central differences of an analytic per-step gradient (T, n) -> (T, n, n)."""
    xu = jnp.concatenate([x, u], axis=1)
    n = xu.shape[1]
    grad_fn = jax.jit(grad_fn)
    cols = []
    for i in range(n):
        d = jnp.zeros_like(xu).at[:, i].set(h)
        gp = np.asarray(grad_fn((xu + d)[:, :DX], (xu + d)[:, DX:]))
        gm = np.asarray(grad_fn((xu - d)[:, :DX], (xu - d)[:, DX:]))
        cols.append((gp - gm) / (2 * h))
    return np.stack(cols, -1)


def full_grad(exp):
    return np.concatenate([exp.lx, exp.lu], axis=-1)


def grad_xu(exp):
    return jnp.concatenate([exp.lx, exp.lu], axis=-1)


def full_hess(exp):
    top = np.concatenate([exp.lxx, np.swapaxes(exp.lux, -1, -2)], axis=-1)
    bottom = np.concatenate([exp.lux, exp.luu], axis=-1)
    return np.concatenate([top, bottom], axis=-2)


def assert_close(a, b, rtol=1e-6, atol=1e-7):
    a, b = np.asarray(a), np.asarray(b)
    scale = max(1.0, float(np.max(np.abs(b)))) if b.size else 1.0
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol * scale)


def assert_expansions_close(a, b, **kw):
    for name in FIELDS:
        assert getattr(a, name).shape == getattr(b, name).shape, name
        assert_close(getattr(a, name), getattr(b, name), **kw)


# ----------------------------------------------------------------------------- shapes


@pytest.mark.parametrize("name", sorted(COSTS))
def test_expansion_shapes_and_dtype(name):
    x, u = trajectory()
    exp = COSTS[name].expand(make_inputs(x, u))
    shapes = {
        "l": (T,),
        "lx": (T, DX),
        "lu": (T, DU),
        "lxx": (T, DX, DX),
        "luu": (T, DU, DU),
        "lux": (T, DU, DX),
    }
    for field, shape in shapes.items():
        arr = getattr(exp, field)
        assert arr.shape == shape, field
        assert arr.dtype == jnp.float64, field
        assert np.all(np.isfinite(arr)), field


# ----------------------------------------------------------------------------- finite differences


@pytest.mark.parametrize("name", [n for n in sorted(COSTS) if not n.startswith(("ee", "sum"))])
def test_state_and_action_costs_match_finite_differences(name):
    """For costs of (x, u) directly, the whole expansion is exact: compare to FD of l."""
    cost = COSTS[name]
    x, u = trajectory()
    exp = cost.expand(make_inputs(x, u))
    grad, hess = fd_expansion(lambda x, u: cost.expand(make_inputs(x, u)).l, x, u)
    assert_close(full_grad(exp), grad, rtol=1e-6, atol=1e-8)
    assert_close(full_hess(exp), hess, rtol=1e-5, atol=1e-6)
    # tighter: FD of the analytic gradient
    hess_g = fd_of_gradient(lambda x, u: grad_xu(cost.expand(make_inputs(x, u))), x, u)
    assert_close(full_hess(exp), hess_g, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
def test_ee_cost_gradient_matches_fd_of_composite_cost(penalty):
    """lx is exact: FD of l(ee(x)) through the true nonlinear kinematics."""
    cost = COSTS[f"ee_{penalty}"]
    x, u = trajectory()
    exp = cost.expand(make_inputs(x, u))
    grad, _ = fd_expansion(lambda x, u: cost.expand(make_inputs(x, u)).l, x, u, h2=1e-3)
    assert_close(full_grad(exp), grad, rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(exp.lu, 0.0)
    np.testing.assert_array_equal(exp.luu, 0.0)
    np.testing.assert_array_equal(exp.lux, 0.0)


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
def test_ee_cost_hessian_is_gauss_newton(penalty):
    """lxx = J^T (d^2 rho / dz^2) J, the residual Hessian taken by autodiff of the formula."""
    cost = COSTS[f"ee_{penalty}"]
    x, u = trajectory()
    inputs = make_inputs(x, u)
    exp = cost.expand(inputs)
    m = ramp_weights(cost.ramp, T, cost.final_weight)
    w = jnp.asarray(cost.weights)
    z = inputs.ee - cost.target
    hz = jax.vmap(jax.hessian(lambda z: rho_ref(penalty, z, w, **PENALTY_KW)))(z)
    J = np.asarray(inputs.ee_jac)
    gn = m[:, None, None] * np.einsum("tex,tef,tfy->txy", J, hz, J)
    assert_close(exp.lxx, gn, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
def test_ee_cost_hessian_neglects_exactly_the_kinematics_curvature(penalty):
    """FD Hessian of the composite = lxx + sum_e (dl/dee_e) d^2 ee_e / dx^2."""
    cost = COSTS[f"ee_{penalty}"]
    x, u = trajectory()
    inputs = make_inputs(x, u)
    exp = cost.expand(inputs)
    m = ramp_weights(cost.ramp, T, cost.final_weight)
    w = jnp.asarray(cost.weights)
    z = inputs.ee - cost.target
    gz = m[:, None] * jax.vmap(jax.grad(lambda z: rho_ref(penalty, z, w, **PENALTY_KW)))(z)
    curvature = np.einsum("te,texy->txy", gz, fk_hess(x))
    hess = fd_of_gradient(lambda x, u: grad_xu(cost.expand(make_inputs(x, u))), x, u)
    # the FD of the analytic gradient J^T g differentiates J too, i.e. the true Hessian
    assert_close(hess[:, :DX, :DX], np.asarray(exp.lxx) + curvature, rtol=1e-6, atol=1e-7)
    assert np.max(np.abs(curvature)) > 1e-2  # the toy kinematics are really nonlinear


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
def test_ee_cost_is_exact_for_affine_kinematics(penalty):
    cost = COSTS[f"ee_{penalty}"]
    A, b = A_FK, C_FK

    def inputs_affine(x, u):
        return CostInputs(x=x, u=u, ee=x @ A.T + b, ee_jac=jnp.broadcast_to(A, (T, DE, DX)))

    x, u = trajectory()
    exp = cost.expand(inputs_affine(x, u))
    grad, hess = fd_expansion(lambda x, u: cost.expand(inputs_affine(x, u)).l, x, u)
    assert_close(full_grad(exp), grad, rtol=1e-6, atol=1e-8)
    assert_close(full_hess(exp), hess, rtol=1e-5, atol=1e-6)


def test_costs_are_separable_in_time():
    """l_t depends on (x_t, u_t) only: the Jacobian of l w.r.t. the trajectory is block-diagonal."""
    x, u = trajectory()
    for name, cost in COSTS.items():
        jx = jax.jit(jax.jacobian(lambda x, c: c.value(make_inputs(x, u))))(x, cost)  # (T, T, dX)
        ju = jax.jit(jax.jacobian(lambda u, c: c.value(make_inputs(x, u))))(u, cost)
        off = ~np.eye(T, dtype=bool)
        assert np.all(np.asarray(jx)[off] == 0.0), name
        assert np.all(np.asarray(ju)[off] == 0.0), name


# ----------------------------------------------------------------------------- autodiff references


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
@pytest.mark.parametrize("scale", [1.0, 1e-2, 0.0])
def test_residual_penalty_matches_autodiff(penalty, scale):
    """Analytic value/gradient/Hessian of each penalty = jax.grad/hessian of the formula,
    also near and at zero residual, where l12 and log are most curved."""
    z = jnp.asarray(_rng(5).normal(size=(T, DE))) * scale
    w = jnp.asarray(_rng(6).uniform(0.1, 3.0, size=(DE,)))
    rho, grad, hess = residual_penalty(penalty, z, w, **PENALTY_KW)

    def ref(z):
        return rho_ref(penalty, z, w, **PENALTY_KW)

    assert_close(rho, jax.vmap(ref)(z), rtol=1e-12, atol=1e-14)
    assert_close(grad, jax.vmap(jax.grad(ref))(z), rtol=1e-10, atol=1e-12)
    assert_close(hess, jax.vmap(jax.hessian(ref))(z), rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("penalty", ["l2", "l12", "log"])
def test_state_cost_matches_autodiff_of_scalar_formula(penalty):
    cost = COSTS[f"state_{penalty}"]
    x, u = trajectory()
    exp = cost.expand(make_inputs(x, u))
    m = ramp_weights(cost.ramp, T, cost.final_weight)

    def total(x):
        z = x - cost.target
        return jnp.sum(m * jax.vmap(lambda z: rho_ref(penalty, z, cost.weights, **PENALTY_KW))(z))

    assert_close(exp.l.sum(), total(x), rtol=1e-12)
    assert_close(exp.lx, jax.grad(total)(x), rtol=1e-10, atol=1e-12)
    H = jax.hessian(total)(x)  # (T, dX, T, dX), block diagonal
    H_diag = np.stack([np.asarray(H)[t, :, t, :] for t in range(T)])
    assert_close(exp.lxx, H_diag, rtol=1e-10, atol=1e-12)


def test_action_cost_matches_autodiff():
    w = jnp.asarray([1e-2, 0.3, 2.0])
    x, u = trajectory()
    exp = ActionCost(w).expand(make_inputs(x, u))

    def total(u):
        return 0.5 * jnp.sum(u * u * w)

    assert_close(exp.l.sum(), total(u), rtol=1e-12)
    assert_close(exp.lu, jax.grad(total)(u), rtol=1e-12)
    assert_close(exp.luu, np.broadcast_to(np.diag(w), (T, DU, DU)), rtol=1e-12)


# ----------------------------------------------------------------------------- closed forms


def test_penalty_values_in_closed_form():
    x = jnp.zeros((T, DX)).at[:, 0].set(1.0)  # z = e_0 with target 0
    u = jnp.zeros((T, DU))
    inp = CostInputs.without_ee(x, u)
    tgt = jnp.zeros(DX)
    # weights act inside the norm: |d|^2 = w_0 z_0^2 = 4
    w = jnp.asarray([4.0, 1.0, 1.0, 1.0])
    l2 = StateCost(tgt, w, penalty="l2", l2_weight=3.0).value(inp)
    assert_close(l2, np.full(T, 0.5 * 3.0 * 4.0), rtol=1e-14)
    l12 = StateCost(tgt, w, penalty="l12", alpha=5.0, l2_weight=1.0, l1_weight=2.0).value(inp)
    assert_close(l12, np.full(T, 0.5 * 4.0 + 2.0 * 3.0), rtol=1e-14)
    log = StateCost(tgt, w, penalty="log", alpha=1e-5, l2_weight=1e-3, log_weight=1.0).value(inp)
    assert_close(log, np.full(T, 1e-3 * 4.0 + np.log(4.0 + 1e-5)), rtol=1e-14)
    # at the target: l12 -> b sqrt(alpha), log -> c log(alpha), both smooth there
    at = CostInputs.without_ee(jnp.zeros((T, DX)), u)
    e = StateCost(tgt, penalty="l12", alpha=1e-4, l1_weight=2.0).expand(at)
    assert_close(e.l, np.full(T, 2.0 * 1e-2), rtol=1e-14)
    np.testing.assert_array_equal(e.lx, 0.0)
    assert_close(e.lxx, np.broadcast_to((1.0 + 2.0 / 1e-2) * np.eye(DX), (T, DX, DX)), rtol=1e-12)
    e = StateCost(tgt, penalty="log", alpha=1e-5, l2_weight=1e-3, log_weight=1.0).expand(at)
    assert_close(e.l, np.full(T, np.log(1e-5)), rtol=1e-14)
    assert np.all(np.isfinite(e.lxx))


def test_action_cost_closed_form():
    u = jnp.asarray(_rng(2).normal(size=(T, DU)))
    inp = CostInputs.without_ee(jnp.zeros((T, DX)), u)
    e = ActionCost(2.0).expand(inp)
    assert_close(e.l, np.sum(u * u, axis=1), rtol=1e-14)
    assert_close(e.lu, 2.0 * u, rtol=1e-14)
    np.testing.assert_array_equal(e.lx, 0.0)
    np.testing.assert_array_equal(e.lxx, 0.0)
    np.testing.assert_array_equal(e.lux, 0.0)


def test_log_penalty_hessian_is_indefinite_away_from_target():
    """Documented: 'log' gives the exact, indefinite Hessian; l2 and l12 are PSD."""
    x, u = trajectory(scale=3.0)
    inp = make_inputs(x, u)
    tgt = jnp.zeros(DX)
    for pen in ("l2", "l12"):
        eig = np.linalg.eigvalsh(StateCost(tgt, penalty=pen).expand(inp).lxx)
        assert np.all(eig >= -1e-12), pen
    eig = np.linalg.eigvalsh(StateCost(tgt, penalty="log", l2_weight=1e-3).expand(inp).lxx)
    assert np.any(eig < 0)


def test_time_varying_target():
    x, u = trajectory()
    tgt = jnp.asarray(_rng(9).normal(size=(T, DX)))
    e = StateCost(tgt, penalty="l2").expand(make_inputs(x, u))
    assert_close(e.lx, x - tgt, rtol=1e-14)
    for t in range(T):
        e_t = StateCost(tgt[t], penalty="l2").expand(make_inputs(x, u))
        assert_close(e.l[t], e_t.l[t], rtol=1e-14)


# ----------------------------------------------------------------------------- symmetry


@pytest.mark.parametrize("name", sorted(COSTS))
def test_hessians_are_symmetric(name):
    x, u = trajectory()
    e = COSTS[name].expand(make_inputs(x, u))
    np.testing.assert_allclose(e.lxx, np.swapaxes(e.lxx, -1, -2), rtol=0, atol=1e-12)
    np.testing.assert_allclose(e.luu, np.swapaxes(e.luu, -1, -2), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- sums, expansions


def test_sum_cost_is_the_weighted_sum():
    x, u = trajectory()
    inp = make_inputs(x, u)
    s = COSTS["sum"]
    got = s.expand(inp)
    want = {f: 0.0 for f in FIELDS}
    for w, c in zip(s.weights, s.costs, strict=True):
        e = c.expand(inp)
        for f in FIELDS:
            want[f] = want[f] + w * np.asarray(getattr(e, f))
    for f in FIELDS:
        assert_close(getattr(got, f), want[f], rtol=1e-13)
    assert_close(s.value(inp), want["l"], rtol=1e-13)
    # default weights are ones; nesting works
    nested = SumCost([SumCost([COSTS["action"]]), COSTS["state_l12"]])
    assert_expansions_close(
        nested.expand(inp), COSTS["action"].expand(inp) + COSTS["state_l12"].expand(inp)
    )


def test_sum_cost_rejects_mismatched_weights():
    with pytest.raises(ValueError):
        SumCost([COSTS["action"], COSTS["state_l2"]], [1.0])
    with pytest.raises(ValueError):
        SumCost([])


def test_expansion_add_and_scale():
    x, u = trajectory()
    inp = make_inputs(x, u)
    a, b = COSTS["ee_l12"].expand(inp), COSTS["action"].expand(inp)
    ab = a + b
    for f in FIELDS:
        assert_close(getattr(ab, f), np.asarray(getattr(a, f)) + np.asarray(getattr(b, f)))
    assert_expansions_close(sum([a, b]), ab)
    s = a.scale(2.5)
    for f in FIELDS:
        assert_close(getattr(s, f), 2.5 * np.asarray(getattr(a, f)))
    wt = jnp.arange(1.0, T + 1)
    s = a.scale(wt)
    for f in FIELDS:
        arr = np.asarray(getattr(a, f))
        assert_close(getattr(s, f), wt.reshape((T,) + (1,) * (arr.ndim - 1)) * arr)
    with pytest.raises(ValueError):
        a.scale(jnp.ones(T + 1))
    z = CostExpansion.zeros(T, DX, DU)
    assert_expansions_close(z + a, a)


def test_value_equals_expansion_l():
    x, u = trajectory()
    inp = make_inputs(x, u)
    for name, c in COSTS.items():
        np.testing.assert_allclose(c.value(inp), c.expand(inp).l, rtol=1e-14, err_msg=name)


# ----------------------------------------------------------------------------- time ramps


def test_ramp_weights_values():
    t = np.arange(1, T + 1) / T
    assert_close(ramp_weights("constant", T), np.ones(T), rtol=0)
    assert_close(ramp_weights("linear", T), t, rtol=1e-15)
    assert_close(ramp_weights("quadratic", T), t**2, rtol=1e-15)
    assert_close(ramp_weights("final_only", T), np.eye(T)[-1], rtol=0)
    for ramp in ("constant", "linear", "quadratic", "final_only"):
        base = np.asarray(ramp_weights(ramp, T))
        scaled = np.asarray(ramp_weights(ramp, T, final_weight=10.0))
        assert_close(scaled[:-1], base[:-1], rtol=0)
        assert_close(scaled[-1], 10.0 * base[-1], rtol=1e-15)
    assert_close(ramp_weights("linear", 1, 4.0), [4.0], rtol=0)
    with pytest.raises(ValueError):
        ramp_weights("cubic", T)


@pytest.mark.parametrize("ramp", ["constant", "linear", "quadratic", "final_only"])
@pytest.mark.parametrize("kind", ["state", "ee"])
def test_ramp_scales_each_step_of_the_expansion(ramp, kind):
    x, u = trajectory()
    inp = make_inputs(x, u)
    if kind == "state":
        base = StateCost(jnp.zeros(DX), 2.0, penalty="l12")
    else:
        base = EndEffectorCost(ee_target(), 2.0, penalty="log", l2_weight=1e-3)
    ramped = dataclasses.replace(base, ramp=ramp, final_weight=7.0)
    m = ramp_weights(ramp, T, 7.0)
    assert_expansions_close(ramped.expand(inp), base.expand(inp).scale(m), rtol=1e-14)


# ----------------------------------------------------------------------------- jit, vmap, pytrees


@pytest.mark.parametrize("name", sorted(COSTS))
def test_expand_is_jittable(name):
    cost = COSTS[name]
    x, u = trajectory()
    inp = make_inputs(x, u)
    eager = cost.expand(inp)
    assert_expansions_close(jax.jit(cost.expand)(inp), eager, rtol=1e-12)
    # the cost itself can be a (traced) argument
    assert_expansions_close(jax.jit(lambda c, i: c.expand(i))(cost, inp), eager, rtol=1e-12)


@pytest.mark.parametrize("name", sorted(COSTS))
def test_expand_vmaps_over_a_batch_of_trajectories(name):
    cost = COSTS[name]
    batch = [make_inputs(*trajectory(seed=s)) for s in range(4)]
    stacked = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *batch)
    got = jax.jit(jax.vmap(cost.expand))(stacked)
    for i, inp in enumerate(batch):
        e = cost.expand(inp)
        for f in FIELDS:
            assert_close(getattr(got, f)[i], getattr(e, f), rtol=1e-12)


def test_vmap_over_cost_targets():
    """One cost per task condition: vmap over a pytree of costs with batched targets."""
    x, u = trajectory()
    inp = make_inputs(x, u)
    targets = jnp.asarray(_rng(11).normal(size=(3, DE)))
    costs = [EndEffectorCost(t, 0.5, penalty="l12", ramp="linear") for t in targets]
    stacked = jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(v) for v in a]), *costs)
    got = jax.vmap(lambda c: c.expand(inp))(stacked)
    for i, c in enumerate(costs):
        assert_close(got.lxx[i], c.expand(inp).lxx, rtol=1e-12)


# ----------------------------------------------------------------------------- validation


def test_invalid_options_and_shapes_raise():
    x, u = trajectory()
    inp = make_inputs(x, u)
    with pytest.raises(ValueError):
        StateCost(jnp.zeros(DX), penalty="huber")
    with pytest.raises(ValueError):
        EndEffectorCost(ee_target(), ramp="exponential")
    with pytest.raises(ValueError):
        StateCost(jnp.zeros(DX + 1)).expand(inp)
    with pytest.raises(ValueError):
        StateCost(jnp.zeros(DX), jnp.ones(DX - 1)).expand(inp)
    bad = dataclasses.replace(inp, ee_jac=inp.ee_jac[:, :, :-1])
    with pytest.raises(ValueError):
        EndEffectorCost(ee_target()).expand(bad)


def test_inputs_without_ee():
    x, u = trajectory()
    inp = CostInputs.without_ee(x, u)
    assert inp.ee.shape == (T, 0) and inp.ee_jac.shape == (T, 0, DX)
    assert (inp.horizon, inp.state_dim, inp.action_dim) == (T, DX, DU)
    e = SumCost([ActionCost(1.0), StateCost(jnp.zeros(DX))]).expand(inp)
    assert_close(e.l, 0.5 * np.sum(u * u, 1) + 0.5 * np.sum(x * x, 1), rtol=1e-14)
