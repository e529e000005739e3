"""Trajectory optimisation under a KL bound: each piece against an independent oracle
(a whole-horizon QP, Monte-Carlo rollouts, hand-computed step-size cases)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import visuomotor  # noqa: F401  (enables float64)
from visuomotor.controllers import LinearGaussianController
from visuomotor.dynamics.linear import InitialState, LinearDynamics
from visuomotor.pytree import pytree_dataclass
from visuomotor.trajopt import (
    ETA_MIN,
    TrajOptError,
    absolute_expansion,
    augmented_cost,
    backward,
    badmm_improvement,
    controller_kl_per_step,
    expected_cost,
    forward,
    improvement,
    lqr_backward,
    neg_log_prev,
    new_step_mult,
    optimize,
    optimize_batch,
    policy_penalty,
    quadratic_cost,
    trajectory_kl,
)

T, DX, DU = 8, 4, 2
N = DX + DU


@pytree_dataclass
class _Cost:
    """Stand-in with the fields of `visuomotor.costs.CostExpansion` (the modules duck-type)."""

    l: jax.Array  # noqa: E741  (the field name of CostExpansion)
    lx: jax.Array
    lu: jax.Array
    lxx: jax.Array
    luu: jax.Array
    lux: jax.Array


def _cost_from_joint(C: np.ndarray, c: np.ndarray, const: np.ndarray) -> _Cost:
    return _Cost(
        l=jnp.asarray(const),
        lx=jnp.asarray(c[:, :DX]),
        lu=jnp.asarray(c[:, DX:]),
        lxx=jnp.asarray(C[:, :DX, :DX]),
        luu=jnp.asarray(C[:, DX:, DX:]),
        lux=jnp.asarray(C[:, DX:, :DX]),
    )


def _random_spd(rng, shape_prefix, d, scale, floor):
    Z = rng.standard_normal((*shape_prefix, d, d))
    return scale * (Z @ np.swapaxes(Z, -1, -2) / d + floor * np.eye(d))


def _random_cost(rng) -> tuple[_Cost, np.ndarray, np.ndarray, np.ndarray]:
    C = _random_spd(rng, (T,), N, 1.0, 0.1)
    c = rng.standard_normal((T, N))
    const = rng.standard_normal(T)
    return _cost_from_joint(C, c, const), C, c, const


def _random_dynamics(rng, noise: float = 1e-2) -> LinearDynamics:
    A = np.eye(DX) + 0.1 * rng.standard_normal((T, DX, DX))
    B = 0.3 * rng.standard_normal((T, DX, DU))
    W = _random_spd(rng, (T,), DX, noise, 0.2)
    return LinearDynamics(
        F=jnp.asarray(np.concatenate([A, B], -1)),
        f=jnp.asarray(0.1 * rng.standard_normal((T, DX))),
        cov=jnp.asarray(W),
    )


def _random_initial(rng, scale: float = 0.05) -> InitialState:
    return InitialState(
        mean=jnp.asarray(rng.standard_normal(DX)),
        cov=jnp.asarray(_random_spd(rng, (), DX, scale, 0.5)),
    )


def _random_controller(rng, gain: float = 0.2, var: float = 0.3) -> LinearGaussianController:
    return LinearGaussianController.from_covariance(
        jnp.asarray(gain * rng.standard_normal((T, DU, DX))),
        jnp.asarray(gain * rng.standard_normal((T, DU))),
        jnp.asarray(_random_spd(rng, (T,), DU, var, 0.5)),
    )


def _rollouts(rng, controller, dynamics, initial, n):
    """Monte-Carlo trajectories: x (n, T, dX), u (n, T, dU)."""
    K, k, Lu = (np.asarray(a) for a in (controller.K, controller.k, controller.chol))
    F, f, W = (np.asarray(a) for a in (dynamics.F, dynamics.f, dynamics.cov))
    Lw = np.linalg.cholesky(W)
    x = rng.multivariate_normal(np.asarray(initial.mean), np.asarray(initial.cov), size=n)
    xs, us = [], []
    for t in range(T):
        u = x @ K[t].T + k[t] + rng.standard_normal((n, DU)) @ Lu[t].T
        xs.append(x)
        us.append(u)
        x = np.concatenate([x, u], 1) @ F[t].T + f[t] + rng.standard_normal((n, DX)) @ Lw[t].T
    return np.stack(xs, 1), np.stack(us, 1)


def _gauss_logpdf(u, mean, cov):
    L = np.linalg.cholesky(cov)
    z = np.linalg.solve(L, (u - mean).T).T
    return -0.5 * np.sum(z**2, -1) - np.sum(np.log(np.diag(L))) - 0.5 * len(cov) * np.log(2 * np.pi)


# ---------------------------------------------------------------------------------------
# Backward pass against a whole-horizon QP


def _brute_force_qp(C, c, const, dynamics):
    """Deterministic problem as one QP in w = [x0; u_0 .. u_{T-1}]: total cost
    1/2 w^T H w + b^T w + r. Returns (H, b, r)."""
    F, f = np.asarray(dynamics.F), np.asarray(dynamics.f)
    dim = DX + T * DU
    M = np.zeros((DX, dim))  # x_t = M w + m
    M[:, :DX] = np.eye(DX)
    m = np.zeros(DX)
    H, b, r = np.zeros((dim, dim)), np.zeros(dim), 0.0
    for t in range(T):
        E = np.zeros((DU, dim))
        E[:, DX + t * DU : DX + (t + 1) * DU] = np.eye(DU)
        G, g = np.vstack([M, E]), np.concatenate([m, np.zeros(DU)])
        H += G.T @ C[t] @ G
        b += G.T @ (c[t] + C[t] @ g)
        r += const[t] + c[t] @ g + 0.5 * g @ C[t] @ g
        M, m = F[t] @ G, F[t] @ g + f[t]
    return H, b, r


def test_backward_pass_matches_whole_horizon_qp():
    rng = np.random.default_rng(1)
    cost, C, c, const = _random_cost(rng)
    dynamics = _random_dynamics(rng)
    H, b, r = _brute_force_qp(C, c, const, dynamics)
    res = lqr_backward(quadratic_cost(cost), dynamics)
    assert bool(res.ok)

    # Optimal cost as a function of x0: Schur complement of the control block.
    Hxx, Hxu, Huu = H[:DX, :DX], H[:DX, DX:], H[DX:, DX:]
    Vxx = Hxx - Hxu @ np.linalg.solve(Huu, Hxu.T)
    vx = b[:DX] - Hxu @ np.linalg.solve(Huu, b[DX:])
    np.testing.assert_allclose(res.Vxx[0], Vxx, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(res.vx[0], vx, rtol=1e-9, atol=1e-9)

    # Open-loop optimal controls and cost from a point x0, via the deterministic controller.
    x0 = rng.standard_normal(DX)
    u_star = -np.linalg.solve(Huu, Hxu.T @ x0 + b[DX:])
    w = np.concatenate([x0, u_star])
    best = 0.5 * w @ H @ w + b @ w + r
    ctrl = res.controller
    det = LinearGaussianController(
        K=ctrl.K, k=ctrl.k, cov=0 * ctrl.cov, chol=0 * ctrl.chol, inv_cov=ctrl.inv_cov
    )
    noiseless = LinearDynamics(F=dynamics.F, f=dynamics.f, cov=0 * dynamics.cov)
    start = InitialState(mean=jnp.asarray(x0), cov=jnp.zeros((DX, DX)))
    marg = forward(det, noiseless, start)
    np.testing.assert_allclose(marg.mu[:, DX:].reshape(-1), u_star, rtol=1e-9, atol=1e-9)
    total = float(jnp.sum(expected_cost(cost, noiseless, start, det)))
    assert total == pytest.approx(best, rel=1e-9, abs=1e-9)
    # ... and any other control sequence costs more.
    w_bad = w + np.concatenate([np.zeros(DX), 1e-2 * rng.standard_normal(T * DU)])
    assert 0.5 * w_bad @ H @ w_bad + b @ w_bad + r > best

    # Max-entropy covariance: Quu^-1, i.e. the inverse Hessian of the cost-to-go in u_{T-1}.
    np.testing.assert_allclose(ctrl.cov[-1], np.linalg.inv(C[-1][DX:, DX:]), rtol=1e-10)
    np.testing.assert_allclose(
        ctrl.cov @ ctrl.inv_cov, np.broadcast_to(np.eye(DU), (T, DU, DU)), atol=1e-10
    )


def test_neg_log_prev_is_the_gaussian_negative_log_density():
    rng = np.random.default_rng(2)
    prev = _random_controller(rng)
    q = neg_log_prev(prev)
    x, u = rng.standard_normal(DX), rng.standard_normal(DU)
    z = np.concatenate([x, u])
    for t in (0, T - 1):
        mean = np.asarray(prev.K[t]) @ x + np.asarray(prev.k[t])
        expect = -_gauss_logpdf(u[None], mean, np.asarray(prev.cov[t]))[0]
        got = float(q.const[t] + q.c[t] @ z + 0.5 * z @ q.C[t] @ z)
        assert got == pytest.approx(expect, rel=1e-10)


def test_tiny_eta_recovers_the_unconstrained_gains_and_huge_eta_the_previous_controller():
    rng = np.random.default_rng(3)
    cost, *_ = _random_cost(rng)
    dynamics, prev = _random_dynamics(rng), _random_controller(rng)
    q = quadratic_cost(cost)
    free = lqr_backward(q, dynamics).controller
    small = backward(q, dynamics, prev, 1e-9)
    np.testing.assert_allclose(small.controller.K, free.K, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(small.controller.k, free.k, rtol=1e-5, atol=1e-6)
    large = backward(q, dynamics, prev, 1e12)
    np.testing.assert_allclose(large.controller.K, prev.K, atol=1e-8)
    np.testing.assert_allclose(large.controller.cov, prev.cov, rtol=1e-8)


# ---------------------------------------------------------------------------------------
# Forward pass and KL against Monte Carlo


def test_forward_pass_matches_monte_carlo_moments():
    rng = np.random.default_rng(4)
    dynamics, initial = _random_dynamics(rng, noise=0.05), _random_initial(rng, scale=0.2)
    controller = _random_controller(rng, gain=0.5)
    marg = forward(controller, dynamics, initial)
    n = 100_000
    x, u = _rollouts(rng, controller, dynamics, initial, n)
    z = np.concatenate([x, u], -1)  # (n, T, N)
    mean = z.mean(0)
    cov = np.einsum("ntj,ntk->tjk", z - mean, z - mean) / (n - 1)
    var = np.diagonal(np.asarray(marg.sigma), axis1=1, axis2=2)  # (T, N)
    # 5 standard errors, elementwise (cov entry s.e. ~ sqrt((S_ii S_jj + S_ij^2) / n)).
    np.testing.assert_array_less(np.abs(mean - marg.mu), 5 * np.sqrt(var / n))
    se_cov = np.sqrt((var[:, :, None] * var[:, None, :] + np.asarray(marg.sigma) ** 2) / n)
    np.testing.assert_array_less(np.abs(cov - marg.sigma), 5 * se_cov)
    # The state covariance does grow from x0's: a propagation that ignored noise would fail.
    assert float(jnp.trace(marg.sigma[-1, :DX, :DX])) > 2 * float(jnp.trace(initial.cov))


def test_closed_form_kl_matches_monte_carlo():
    rng = np.random.default_rng(5)
    dynamics, initial = _random_dynamics(rng, noise=0.05), _random_initial(rng, scale=0.2)
    new, old = _random_controller(rng, gain=0.4), _random_controller(rng, gain=0.4)
    marg = forward(new, dynamics, initial)
    kl = float(trajectory_kl(new, old, marg.mu, marg.sigma))
    n = 100_000
    x, u = _rollouts(rng, new, dynamics, initial, n)
    log_ratio = np.zeros(n)
    for t in range(T):
        for ctrl, sign in ((new, 1.0), (old, -1.0)):
            mean = x[:, t] @ np.asarray(ctrl.K[t]).T + np.asarray(ctrl.k[t])
            log_ratio += sign * _gauss_logpdf(u[:, t], mean, np.asarray(ctrl.cov[t]))
    assert kl > 1.0  # a non-trivial pair
    assert abs(log_ratio.mean() - kl) < 5 * log_ratio.std() / np.sqrt(n)
    per_step = controller_kl_per_step(new, new, marg.mu, marg.sigma)
    np.testing.assert_allclose(per_step, 0.0, atol=1e-10)


# ---------------------------------------------------------------------------------------
# eta search


def _problem(seed, noise=1e-2):
    rng = np.random.default_rng(seed)
    cost, *_ = _random_cost(rng)
    return cost, _random_dynamics(rng, noise), _random_initial(rng), _random_controller(rng)


@pytest.mark.parametrize(
    ("seed", "epsilon", "eta0"), [(10, 0.5, 1.0), (11, 2.0, 1e-3), (12, 8.0, 1e4)]
)
def test_eta_search_meets_the_kl_bound(seed, epsilon, eta0):
    cost, dynamics, initial, prev = _problem(seed)
    res = optimize(cost, dynamics, initial, prev, epsilon, eta0)
    assert bool(res.converged) and not bool(res.inactive) and not bool(res.failed)
    assert abs(float(res.kl) - epsilon) <= 0.1 * epsilon
    assert 1 <= int(res.rounds) <= 50
    # The reported KL and marginals belong to the returned controller.
    marg = forward(res.controller, dynamics, initial)
    np.testing.assert_allclose(res.mu, marg.mu, rtol=1e-10, atol=1e-12)
    assert float(trajectory_kl(res.controller, prev, marg.mu, marg.sigma)) == pytest.approx(
        float(res.kl)
    )
    np.testing.assert_allclose(
        backward(quadratic_cost(cost), dynamics, prev, res.eta).controller.K, res.controller.K
    )
    # It improves on the previous controller, and a looser bound improves more.
    before = float(jnp.sum(expected_cost(cost, dynamics, initial, prev)))
    after = float(jnp.sum(expected_cost(cost, dynamics, initial, res.controller)))
    looser = optimize(cost, dynamics, initial, prev, 3 * epsilon, float(res.eta))
    assert (
        float(jnp.sum(expected_cost(cost, dynamics, initial, looser.controller))) < after < before
    )


def _reference_search(cost, dynamics, initial, prev, epsilon, eta):
    """The reference procedure written as a plain Python loop over the jitted passes."""
    lo, hi = 1e-8, 1e16
    q = quadratic_cost(cost)
    rounds = 0
    while rounds < 50:
        rounds += 1
        res = backward(q, dynamics, prev, eta)
        marg = forward(res.controller, dynamics, initial)
        kl, eta = float(trajectory_kl(res.controller, prev, marg.mu, marg.sigma)), float(res.eta)
        if abs(kl - epsilon) <= 0.1 * epsilon:
            break
        if kl < epsilon:
            hi = eta
            eta = max(np.sqrt(lo * hi), 0.1 * hi)
        else:
            lo = eta
            eta = min(np.sqrt(lo * hi), 10.0 * lo)
    return eta, kl, rounds


@pytest.mark.parametrize(("seed", "epsilon", "eta0"), [(14, 0.3, 1e6), (15, 5.0, 1e-6)])
def test_eta_search_follows_the_reference_moves(seed, epsilon, eta0):
    cost, dynamics, initial, prev = _problem(seed)
    eta, kl, rounds = _reference_search(cost, dynamics, initial, prev, epsilon, eta0)
    res = optimize(cost, dynamics, initial, prev, epsilon, eta0)
    assert rounds >= 4  # far from the start: several bracket moves
    assert int(res.rounds) == rounds
    assert float(res.eta) == pytest.approx(eta, rel=1e-12)
    assert float(res.kl) == pytest.approx(kl, rel=1e-9)


def test_inactive_constraint_returns_the_unconstrained_optimum():
    cost, dynamics, initial, prev = _problem(13)
    res = optimize(cost, dynamics, initial, prev, 1e6)
    assert bool(res.converged) and bool(res.inactive)
    assert float(res.kl) < 1e6 and float(res.eta) <= ETA_MIN * 1.001
    free = lqr_backward(quadratic_cost(cost), dynamics).controller
    np.testing.assert_allclose(res.controller.K, free.K, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(res.controller.k, free.k, rtol=1e-5, atol=1e-6)


def test_batched_search_equals_one_by_one():
    problems = [_problem(s) for s in (20, 21, 22)]
    eps = jnp.array([0.5, 2.0, 4.0])
    stack = lambda *xs: jnp.stack([jnp.asarray(a) for a in xs])  # noqa: E731
    batched = [jax.tree_util.tree_map(stack, *(p[i] for p in problems)) for i in range(4)]
    res = optimize_batch(*batched, eps, jnp.ones(3))
    for i, p in enumerate(problems):
        one = optimize(*p, float(eps[i]))
        assert bool(res.converged[i])
        assert float(res.eta[i]) == pytest.approx(float(one.eta), rel=1e-12)
        np.testing.assert_allclose(res.controller.K[i], one.controller.K, rtol=1e-9, atol=1e-12)


def _concave_problem(curvature):
    """Cost strictly concave in u (luu = -curvature I): Quu is not PD at small eta."""
    rng = np.random.default_rng(30)
    _, C, c, const = _random_cost(rng)
    C = C.copy()
    C[:, DX:, DX:] = -curvature * np.eye(DU)
    C[:, DX:, :DX] = 0.0
    C[:, :DX, DX:] = 0.0
    prev = LinearGaussianController.from_covariance(
        jnp.zeros((T, DU, DX)), jnp.zeros((T, DU)), jnp.broadcast_to(jnp.eye(DU), (T, DU, DU))
    )
    return _cost_from_joint(C, c, const), _random_dynamics(rng), _random_initial(rng), prev


def test_non_pd_quu_raises_eta_and_the_search_still_succeeds():
    cost, dynamics, initial, prev = _concave_problem(3.0)
    q = quadratic_cost(cost)
    assert not bool(lqr_backward(_aug(q, prev, 1.0), dynamics).ok)
    res = backward(q, dynamics, prev, 1.0)
    assert bool(res.ok) and float(res.eta) > 3.0  # -3/eta + 1 needs eta > 3 at the last step
    steps = (float(res.eta) - 1.0) / 1e-4  # eta = eta0 + 1e-4 * 2^j
    assert steps == pytest.approx(2.0 ** round(np.log2(steps)), rel=1e-9)
    # The previous doubling would not have been PD.
    assert not bool(lqr_backward(_aug(q, prev, 1.0 + 0.5e-4 * steps), dynamics).ok)

    epsilon = 1.0
    out = optimize(cost, dynamics, initial, prev, epsilon, 1.0)
    assert bool(out.converged) and not bool(out.failed)
    assert abs(float(out.kl) - epsilon) <= 0.1 * epsilon
    assert float(out.eta) > 3.0
    assert bool(jnp.all(jnp.linalg.eigvalsh(out.controller.inv_cov) > 0))


def test_hopeless_problem_fails_cleanly():
    cost, dynamics, initial, prev = _concave_problem(1e22)  # -1e22 / 1e16 + 1 < 0
    with pytest.raises(TrajOptError):
        optimize(cost, dynamics, initial, prev, 1.0)
    res = optimize(cost, dynamics, initial, prev, 1.0, check=False)
    assert bool(res.failed) and not bool(res.converged)


def _aug(q, prev, eta):
    return augmented_cost(q, prev, jnp.asarray(eta))


# ---------------------------------------------------------------------------------------
# Step size


@pytest.mark.parametrize(
    ("predicted", "actual", "mult", "expected"),
    [
        (1.0, 0.5, 1.0, 1.0),  # 1 / (2 * 0.5)
        (2.0, 0.0, 1.0, 0.5),  # 2 / (2 * 2)
        (1.0, 0.75, 0.5, 1.0),  # 0.5 * 1 / (2 * 0.25)
        (1.0, 1.0, 1.0, 5.0),  # denominator floored at 1e-4 -> 5000, clipped to 5
        (1.0, 2.0, 1.0, 5.0),  # reality beat the prediction: same floor
        (1.0, -9.0, 1.0, 0.1),  # 1 / 20 = 0.05, clipped up to 0.1
        (-1.0, 0.0, 1.0, 0.1),  # predicted worse: negative ratio, clipped to 0.1
        (1.0, 1.0, 4.0, 10.0),  # 4 * 5 = 20 > max_mult 10
        (1.0, -9.0, 0.05, 0.01),  # 0.05 * 0.1 = 0.005 < min_mult 0.01
    ],
)
def test_step_multiplier_rule(predicted, actual, mult, expected):
    assert float(new_step_mult(predicted, actual, mult)) == pytest.approx(expected, rel=1e-12)


def test_step_multiplier_custom_bounds():
    assert float(new_step_mult(1.0, 1.0, 1.0, min_mult=0.5, max_mult=2.0)) == 2.0
    assert float(new_step_mult(1.0, -9.0, 1.0, min_mult=0.5, max_mult=2.0)) == 0.5
    assert float(new_step_mult(1.0, 0.5, 1.5, min_mult=0.5, max_mult=2.0)) == 1.5


def test_laplace_cost_estimate_by_hand_and_improvements():
    # One step, scalar state and action: c = 2 + x + 1/2 * 3 x^2 + 1/2 * 4 u^2 + u x,
    # x ~ N(1, 0.5), u = 2x + 1 + N(0, 0.25): E[u] = 3, Var u = 4 * 0.5 + 0.25, Cov = 1.
    one = lambda v: jnp.asarray(v, float).reshape(1, 1, 1)  # noqa: E731
    cost = _Cost(
        l=jnp.array([2.0]), lx=jnp.array([[1.0]]), lu=jnp.array([[0.0]]),
        lxx=one(3.0), luu=one(4.0), lux=one(1.0),
    )  # fmt: skip
    dyn = LinearDynamics(F=jnp.zeros((1, 1, 2)), f=jnp.zeros((1, 1)), cov=one(1.0))
    init = InitialState(mean=jnp.array([1.0]), cov=jnp.array([[0.5]]))
    ctrl = LinearGaussianController.from_covariance(one(2.0), jnp.array([[1.0]]), one(0.25))
    ex2, eu2, exu = 1 + 0.5, 9 + 2.25, 3 + 1.0
    by_hand = 2 + 1 + 1.5 * ex2 + 2 * eu2 + exu
    assert float(expected_cost(cost, dyn, init, ctrl)[0]) == pytest.approx(by_hand, rel=1e-12)

    other = LinearGaussianController.from_covariance(one(0.0), jnp.array([[0.0]]), one(1.0))
    init2 = InitialState(mean=jnp.array([0.0]), cov=jnp.array([[1.0]]))
    imp = improvement(other, ctrl, cost, dyn, init, cost, dyn, init2)
    prev_cost = 2 + 1 + 1.5 * 1.5 + 2 * 1.0
    new_on_cur = 2 + 0 + 1.5 * 1.0 + 2 * (4 + 1 + 0.25) + 2.0
    assert float(imp.previous) == pytest.approx(prev_cost)
    assert float(imp.predicted_impr) == pytest.approx(prev_cost - by_hand)
    assert float(imp.actual_impr) == pytest.approx(prev_cost - new_on_cur)
    # Mirror descent's rule: the actual outcome is another controller's (the network's
    # new linearisation) under the current fit; previous and predicted are unchanged.
    mirror = improvement(other, ctrl, cost, dyn, init, cost, dyn, init2, actual_controller=other)
    other_on_cur = 2 + 0 + 1.5 * 1.0 + 2 * 1.0
    assert float(mirror.predicted_impr) == pytest.approx(prev_cost - by_hand)
    assert float(mirror.actual_impr) == pytest.approx(prev_cost - other_on_cur)


def _monte_carlo_penalty(rng, controller, policy, nu, dynamics, initial, n=100_000):
    """sum_t nu_t E_p[log p(u_t|x_t) - log pi(u_t|x_t)] over sampled trajectories: the
    penalty without the forward pass or the closed-form KL; (mean, standard error)."""
    x, u = _rollouts(rng, controller, dynamics, initial, n)
    total = np.zeros(n)
    for t in range(T):
        for ctrl, sign in ((controller, 1.0), (policy, -1.0)):
            mean = x[:, t] @ np.asarray(ctrl.K[t]).T + np.asarray(ctrl.k[t])
            total += sign * nu[t] * _gauss_logpdf(u[:, t], mean, np.asarray(ctrl.cov[t]))
    return total.mean(), total.std() / np.sqrt(n)


def test_badmm_improvement_adds_the_nu_weighted_kl_to_the_network():
    rng = np.random.default_rng(11)
    cost, *_ = _random_cost(rng)
    prev_dyn, cur_dyn = _random_dynamics(rng, noise=0.05), _random_dynamics(rng, noise=0.05)
    prev_init, cur_init = _random_initial(rng, 0.2), _random_initial(rng, 0.2)
    prev, new = _random_controller(rng, gain=0.4), _random_controller(rng, gain=0.4)
    prev_policy, cur_policy = _random_controller(rng, 0.4), _random_controller(rng, 0.4)
    nu = jnp.asarray(rng.uniform(0.1, 3.0, T))  # varying over time
    args = (prev, new, cost, prev_dyn, prev_init, cost, cur_dyn, cur_init)
    plain = improvement(*args)
    augmented = badmm_improvement(*args, prev_policy, cur_policy, nu)
    # Each estimate gains its penalty, each under its own fit and linearisation.
    for name, controller, policy, dyn, init in [
            ("previous", prev, prev_policy, prev_dyn, prev_init),
            ("predicted", new, prev_policy, prev_dyn, prev_init),
            ("actual", new, cur_policy, cur_dyn, cur_init)]:
        added = float(getattr(augmented, name) - getattr(plain, name))
        mc, se = _monte_carlo_penalty(rng, controller, policy, np.asarray(nu), dyn, init)
        assert added > 1.0 and abs(added - mc) < 5 * se, (name, added, mc, se)
    assert float(augmented.predicted_impr) == pytest.approx(
        float(augmented.previous - augmented.predicted))
    assert float(augmented.actual_impr) == pytest.approx(
        float(augmented.previous - augmented.actual))
    # Without the penalty's weight it is the controllers' rule; a controller equal to
    # the network pays none.
    zero = badmm_improvement(*args, prev_policy, cur_policy, jnp.zeros(T))
    for name in ("previous", "predicted", "actual"):
        assert float(getattr(zero, name)) == pytest.approx(float(getattr(plain, name)))
    assert float(policy_penalty(prev_dyn, prev_init, new, new, nu)) == pytest.approx(
        0.0, abs=1e-10)


# ---------------------------------------------------------------------------------------
# Expansions around a trajectory


def _quad(cost, t, x, u):
    return float(
        cost.l[t] + cost.lx[t] @ x + cost.lu[t] @ u + 0.5 * x @ cost.lxx[t] @ x
        + 0.5 * u @ cost.luu[t] @ u + u @ cost.lux[t] @ x
    )  # fmt: skip


def test_absolute_expansion_is_the_same_quadratic():
    rng = np.random.default_rng(40)
    around, *_ = _random_cost(rng)
    xb, ub = rng.standard_normal((T, DX)), rng.standard_normal((T, DU))
    absolute = absolute_expansion(around, xb, ub)
    for t in (0, T - 1):
        x, u = rng.standard_normal(DX), rng.standard_normal(DU)
        expect = _quad(around, t, x - xb[t], u - ub[t])
        assert _quad(absolute, t, x, u) == pytest.approx(expect, rel=1e-10)


def test_works_with_the_cost_module_expansion():
    costs = pytest.importorskip("visuomotor.costs")
    rng = np.random.default_rng(41)
    stand_in, dynamics, initial, prev = _problem(41)
    real = costs.CostExpansion(
        **{f: getattr(stand_in, f) for f in ("l", "lx", "lu", "lxx", "luu", "lux")}
    )
    xb, ub = rng.standard_normal((T, DX)), rng.standard_normal((T, DU))
    shifted = absolute_expansion(real, xb, ub)
    assert isinstance(shifted, costs.CostExpansion)
    res = optimize(shifted, dynamics, initial, prev, 1.0)
    ref = optimize(absolute_expansion(stand_in, xb, ub), dynamics, initial, prev, 1.0)
    assert bool(res.converged)
    np.testing.assert_allclose(res.controller.K, ref.controller.K, rtol=1e-12, atol=1e-12)
