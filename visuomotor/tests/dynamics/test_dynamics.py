"""Dynamics fitting: NIW regression, GMM EM, GMM prior, initial state."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import visuomotor  # noqa: F401  (enables float64)
from visuomotor.dynamics import (
    GMMPrior,
    GMMState,
    LinearDynamics,
    NIWPrior,
    fit_dynamics,
    fit_initial_state,
    gmm_em,
)
from visuomotor.dynamics.gmm import inv_lower_triangular, kmeanspp_init

DX, DU = 3, 2


def linear_samples(rng, n, horizon, noise=0.05):
    """Samples from known time-varying linear dynamics; returns x, u, F, f, noise cov."""
    F = np.concatenate(
        [np.eye(DX) + 0.1 * rng.normal(size=(horizon, DX, DX)), rng.normal(size=(horizon, DX, DU))],
        axis=2,
    )
    f = rng.normal(size=(horizon, DX))
    a = noise * rng.normal(size=(horizon, DX, DX))
    cov = a @ np.swapaxes(a, 1, 2) + noise**2 * np.eye(DX)
    x = np.zeros((n, horizon, DX))
    u = rng.normal(size=(n, horizon, DU))
    x[:, 0] = rng.normal(size=(n, DX))
    for t in range(horizon - 1):
        xu = np.concatenate([x[:, t], u[:, t]], axis=1)
        eps = rng.multivariate_normal(np.zeros(DX), cov[t], size=n)
        x[:, t + 1] = xu @ F[t].T + f[t] + eps
    return x, u, F, f, cov


def least_squares(x, u, t):
    a = np.concatenate([x[:, t], u[:, t], np.ones((x.shape[0], 1))], axis=1)
    coef, *_ = np.linalg.lstsq(a, x[:, t + 1], rcond=None)
    resid = x[:, t + 1] - a @ coef
    return coef[:-1].T, coef[-1], resid.T @ resid / x.shape[0]


@pytest.mark.parametrize("vague", [None, "tiny"])
def test_vague_prior_gives_least_squares(vague):
    rng = np.random.default_rng(0)
    x, u, *_ = linear_samples(rng, n=30, horizon=5)
    d = 2 * DX + DU
    prior = None
    if vague == "tiny":
        prior = NIWPrior(mu0=jnp.ones(d), Phi=1e-9 * jnp.eye(d), m=jnp.array(1e-9), n0=1e-9)
    dyn = fit_dynamics(x, u, prior, regularization=0.0)
    assert isinstance(dyn, LinearDynamics)
    assert (
        dyn.F.shape == (5, DX, DX + DU) and dyn.f.shape == (5, DX) and dyn.cov.shape == (5, DX, DX)
    )
    for t in range(4):
        F, f, cov = least_squares(x, u, t)
        np.testing.assert_allclose(dyn.F[t], F, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(dyn.f[t], f, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(dyn.cov[t], cov, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(dyn.F[-1], 0.0)
    np.testing.assert_array_equal(dyn.cov[-1], 0.0)


def test_strong_prior_gives_the_priors_conditional():
    rng = np.random.default_rng(1)
    x, u, *_ = linear_samples(rng, n=10, horizon=3)
    d = 2 * DX + DU
    mean = rng.normal(size=d)
    a = rng.normal(size=(d, d))
    cov = a @ a.T + 0.1 * np.eye(d)
    dyn = fit_dynamics(x, u, NIWPrior.from_gaussian(mean, cov, strength=1e10), regularization=0.0)
    i = DX + DU
    F = np.linalg.solve(cov[:i, :i], cov[:i, i:]).T
    f = mean[i:] - F @ mean[:i]
    cond = cov[i:, i:] - F @ cov[:i, i:]
    for t in range(2):
        np.testing.assert_allclose(dyn.F[t], F, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(dyn.f[t], f, rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(dyn.cov[t], cond, rtol=1e-6, atol=1e-7)


def test_niw_posterior_matches_formula():
    """A moderate prior: the MAP from the paper's formula, with the posterior mean."""
    rng = np.random.default_rng(2)
    x, u, *_ = linear_samples(rng, n=4, horizon=2)
    d, i, n = 2 * DX + DU, DX + DU, 4
    mu0, phi, m, n0 = rng.normal(size=d), 2.0 * np.eye(d), 1.5, 0.7
    pts = np.concatenate([x[:, 0], u[:, 0], x[:, 1]], axis=1)
    mu_hat = pts.mean(axis=0)
    emp = np.cov(pts.T, bias=True)
    dd = np.outer(mu_hat - mu0, mu_hat - mu0)
    sigma = (phi + n * emp + n * m / (n + m) * dd) / (n + n0)
    mu = (m * mu0 + n * mu_hat) / (n + m)
    sxx = sigma[:i, :i] + 1e-6 * np.eye(i)  # the diagonal only
    F = np.linalg.solve(sxx, sigma[:i, i:]).T
    dyn = fit_dynamics(x, u, NIWPrior(mu0=mu0, Phi=phi, m=m, n0=n0))
    np.testing.assert_allclose(dyn.F[0], F, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dyn.f[0], mu[i:] - F @ mu[:i], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(dyn.cov[0], sigma[i:, i:] - F @ sxx @ F.T, rtol=1e-9, atol=1e-12)


def test_enough_data_recovers_true_dynamics():
    rng = np.random.default_rng(3)
    x, u, F, f, cov = linear_samples(rng, n=4000, horizon=3, noise=0.1)
    dyn = fit_dynamics(x, u)
    for t in range(2):
        np.testing.assert_allclose(dyn.F[t], F[t], atol=0.03)
        np.testing.assert_allclose(dyn.f[t], f[t], atol=0.03)
        np.testing.assert_allclose(dyn.cov[t], cov[t], atol=0.1 * np.abs(cov[t]).max())


def test_per_step_protocol_prior_equals_batched_prior():
    rng = np.random.default_rng(4)
    x, u, *_ = linear_samples(rng, n=3, horizon=4)
    d = 2 * DX + DU
    priors = [NIWPrior.from_gaussian(rng.normal(size=d), np.eye(d), 2.0 + t) for t in range(3)]

    class PerStep:
        def step_prior(self, points):
            t = int(np.argmin([np.abs(points[:, 0] - x[:, s, 0]).sum() for s in range(3)]))
            return priors[t]

    batched = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *priors)
    a, b = fit_dynamics(x, u, PerStep()), fit_dynamics(x, u, batched)
    np.testing.assert_allclose(a.F, b.F, rtol=1e-12)
    np.testing.assert_allclose(a.cov, b.cov, rtol=1e-12)
    assert not np.allclose(a.F[0], fit_dynamics(x, u, priors[2]).F[0])


# --- GMM --------------------------------------------------------------------


def blobs(rng, per=150, dim=4, degenerate=True):
    centres = 4.0 * rng.normal(size=(3, dim))
    pts = []
    for c in centres:
        a = rng.normal(size=(dim, dim))
        pts.append(c + rng.normal(size=(per, dim)) @ a)
    pts = np.concatenate(pts)
    if degenerate:  # a nearly deterministic coordinate, like x_{t+1} given x_t, u_t
        pts[:, -1] = pts[:, :-1] @ rng.normal(size=dim - 1) + 1e-4 * rng.normal(size=len(pts))
    return pts


def test_em_never_decreases_the_objective():
    checked = 0
    for seed in range(3):
        pts = blobs(np.random.default_rng(seed), degenerate=seed != 1)
        for k in (3, 4):
            fit = gmm_em(pts, num_clusters=k, key=jax.random.PRNGKey(seed), tol=0.0)
            n_iter = fit.num_iterations
            assert n_iter > 10
            ll = np.asarray(fit.loglik)[:n_iter]
            reseeded = np.asarray(fit.reseeded)[:n_iter]
            steps = np.diff(ll)[reseeded[:-1] == 0]
            checked += steps.size
            assert (steps >= -1e-9 * np.abs(ll[1:]).max()).all(), (seed, k, steps.min())
            assert ll[-1] > ll[0]
            np.testing.assert_allclose(np.asarray(fit.state.weights).sum(), 1.0)
    assert checked > 100


def test_warm_start_from_converged_model_stays_converged():
    pts = blobs(np.random.default_rng(6))
    fit = gmm_em(pts, num_clusters=3, tol=1e-10)
    assert fit.num_iterations < 100
    warm = gmm_em(pts, init=fit.state, tol=1e-9)
    assert warm.num_iterations == 2
    ll = np.asarray(warm.loglik)[:2]
    assert ll[1] >= ll[0] - 1e-9 * abs(ll[0])
    # EM evaluates the quadratic terms from uncentred second moments: on this blob's
    # nearly deterministic coordinate (precision ~1e8) rounding leaves ~1e-9 relative
    np.testing.assert_allclose(ll[0], np.nanmax(np.asarray(fit.loglik)), rtol=1e-8)
    np.testing.assert_allclose(warm.state.means, fit.state.means, atol=1e-4)
    np.testing.assert_allclose(warm.state.weights, fit.state.weights, atol=1e-6)


def test_em_statistics_match_the_direct_formulas():
    """The E-step's sufficient-statistics form equals the log-likelihood from the
    differences p - mu, and its M-step equals the weighted mean and covariance."""
    from visuomotor.dynamics.gmm import _e_step, _log_gaussians, _m_step, packed_second_moments

    pts = jnp.asarray(blobs(np.random.default_rng(8)))
    pts = pts - pts.mean(axis=0)
    state = gmm_em(pts, num_clusters=3, iterations=3).state
    weights = jnp.ones(len(pts))
    active = jnp.ones(3, bool)
    objective, stats, logp = _e_step(state, pts, packed_second_moments(pts), weights,
                                     active, jnp.asarray(0.0))
    logjoint = _log_gaussians(state, pts) + jnp.log(state.weights)
    direct = jax.scipy.special.logsumexp(logjoint, axis=1)
    # uncentred quadratic terms: rounding of |p|^2 times the precision (~1e8 along the
    # nearly deterministic coordinate) leaves ~1e-6 nats per point, ~1e-9 relative
    np.testing.assert_allclose(logp, direct, atol=2e-6)
    np.testing.assert_allclose(objective, direct.sum(), rtol=1e-8)
    new = _m_step(stats, weights, active, jnp.asarray(0.0))
    resp = np.exp(np.asarray(logjoint - direct[:, None]))
    for k in range(3):
        mean = resp[:, k] @ pts / resp[:, k].sum()
        cov = (resp[:, k, None] * (pts - mean)).T @ (pts - mean) / resp[:, k].sum()
        np.testing.assert_allclose(new.means[k], mean, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(new.covs[k], cov, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(new.weights, resp.mean(axis=0), rtol=1e-8)


def test_clusters_that_lose_their_mass_are_reseeded():
    rng = np.random.default_rng(7)
    pts = blobs(rng, degenerate=False)
    dim = pts.shape[1]
    centred = gmm_em(pts, num_clusters=3).state
    far = GMMState(
        weights=jnp.concatenate([centred.weights * 0.9, jnp.array([0.1])]),
        means=jnp.concatenate([centred.means, 1e3 * jnp.ones((1, dim))]),
        covs=jnp.concatenate([centred.covs, jnp.eye(dim)[None]]),
    )
    fit = gmm_em(pts, init=far)
    reseeded = np.asarray(fit.reseeded)
    assert reseeded[0] == 1  # the far cluster got no points in the first E-step
    weights = np.asarray(fit.state.weights)
    assert (weights > 1e-4 / 4).all()
    assert np.abs(np.asarray(fit.state.means[3])).max() < np.abs(pts).max()
    # and a healthy model is left alone
    assert np.asarray(gmm_em(pts, init=centred).reseeded).sum() == 0


def test_padded_em_gives_the_unpadded_fit():
    """Zero-weight padding points and inactive clusters leave the fit unchanged."""
    pts = blobs(np.random.default_rng(12))
    key = jax.random.PRNGKey(3)
    plain = gmm_em(pts, num_clusters=3, key=key)
    padded_pts = np.concatenate([pts, np.zeros((200, pts.shape[1]))])
    weights = np.concatenate([np.ones(len(pts)), np.zeros(200)])
    init = kmeanspp_init(key, jnp.asarray(padded_pts), 5, 1e-6, jnp.asarray(weights), 3)
    assert np.asarray(init.weights)[3:].sum() == 0.0
    padded = gmm_em(padded_pts, init=init, point_weights=weights)
    n = plain.num_iterations
    assert padded.num_iterations == n > 3
    # equal up to rounding (sums over more terms), which EM on these nearly degenerate
    # points amplifies slowly from iteration to iteration
    np.testing.assert_allclose(padded.loglik[:n], plain.loglik[:n], rtol=1e-7)
    np.testing.assert_array_equal(padded.reseeded, plain.reseeded)
    np.testing.assert_allclose(padded.state.weights[:3], plain.state.weights, atol=1e-7)
    np.testing.assert_allclose(padded.state.means[:3], plain.state.means, atol=1e-5)
    np.testing.assert_allclose(padded.state.covs[:3], plain.state.covs, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(padded.state.weights[3:], 0.0)
    # max_iterations stops early without recompiling for another length
    short = gmm_em(padded_pts, init=init, point_weights=weights, max_iterations=2)
    assert short.num_iterations == 2 and short.loglik.shape == plain.loglik.shape
    np.testing.assert_allclose(short.loglik[:2], plain.loglik[:2], rtol=1e-8)


def test_inv_lower_triangular():
    rng = np.random.default_rng(13)
    a = rng.normal(size=(4, 59, 59))
    chol = np.linalg.cholesky(a @ np.swapaxes(a, 1, 2) + 1e-3 * np.eye(59))
    inv = np.asarray(inv_lower_triangular(jnp.asarray(chol)))
    np.testing.assert_array_equal(np.triu(inv, 1), 0.0)
    np.testing.assert_allclose(inv @ chol, np.broadcast_to(np.eye(59), inv.shape), atol=1e-8)


def test_gmm_prior_compiles_once_while_the_buffer_fills():
    from visuomotor.dynamics.gmm import _em

    rng = np.random.default_rng(14)
    prior = GMMPrior(max_samples=12, max_clusters=6, min_samples_per_cluster=20)
    x, u = nonlinear_rollouts(rng, 3, 0.0)
    prior.update(x, u)
    before = _em._cache_size()
    ks = []
    for _ in range(3):  # 6, 9, 12 trajectories: M and K change, shapes do not
        x, u = nonlinear_rollouts(rng, 3, 0.0)
        fit = prior.update(x, u)
        ks.append(prior.num_clusters)
        assert fit.state.num_clusters == prior.gmm.num_clusters == prior.num_clusters
        dyn = fit_dynamics(x, u, prior)
        assert np.isfinite(np.asarray(dyn.F)).all()
    assert len(set(ks)) > 1
    assert _em._cache_size() == before


# --- GMM prior on a nonlinear system ----------------------------------------

NX, NU, HORIZON = 4, 2, 20


def nonlinear_rollouts(rng, n, k_actions, noise=1e-3):
    """A random smooth nonlinear system, driven by open-loop actions k_actions + noise."""
    w = np.random.default_rng(100)
    w1, b1 = w.normal(size=(16, NX + NU)), w.normal(size=16)
    w2 = w.normal(size=(NX, 16)) / 4.0
    x = np.zeros((n, HORIZON, NX))
    u = k_actions + 0.5 * rng.normal(size=(n, HORIZON, NU))
    x[:, 0] = 0.2 * rng.normal(size=(n, NX))
    for t in range(HORIZON - 1):
        xu = np.concatenate([x[:, t], u[:, t]], axis=1)
        x[:, t + 1] = x[:, t] + 0.3 * np.tanh(xu @ w1.T + b1) @ w2.T
        x[:, t + 1] += noise * rng.normal(size=(n, NX))
    return x, u


def prediction_error(dyn, x, u):
    xu = np.concatenate([x[:, :-1], u[:, :-1]], axis=2)
    pred = np.einsum("tij,ntj->nti", np.asarray(dyn.F[:-1]), xu) + np.asarray(dyn.f[:-1])
    return float(np.mean((pred - x[:, 1:]) ** 2))


@pytest.mark.parametrize("n", [2, 3, 5])
def test_gmm_prior_improves_fit_from_few_samples(n):
    rng = np.random.default_rng(8)
    k = 0.5 * np.sin(np.linspace(0, 3, HORIZON))[:, None] * np.ones(NU)
    # earlier iterations, with somewhat different controllers (20 - n trajectories, so that
    # every case fits the mixture to the same number of points and compiles once)
    old = [nonlinear_rollouts(rng, 20 - n, k + 0.2 * rng.normal(size=k.shape))]
    x, u = nonlinear_rollouts(rng, n, k)
    prior = GMMPrior(min_samples_per_cluster=40)
    prior.update(np.concatenate([old[0][0], x]), np.concatenate([old[0][1], u]))
    held_x, held_u = nonlinear_rollouts(rng, 50, k)
    with_prior = prediction_error(fit_dynamics(x, u, prior), held_x, held_u)
    without = prediction_error(fit_dynamics(x, u), held_x, held_u)
    assert with_prior < 0.3 * without, (with_prior, without)


def test_gmm_prior_bookkeeping_and_hyperparameters():
    rng = np.random.default_rng(9)
    prior = GMMPrior(max_samples=20, min_samples_per_cluster=40, strength=2.0)
    assert prior.num_clusters_for(10) == 2 and prior.num_clusters_for(10_000) == 20
    old = nonlinear_rollouts(rng, 20, 0.0)
    x, u = nonlinear_rollouts(rng, 20, 0.0)
    prior.update(*old)
    first = prior.update(x, u)
    assert prior.num_trajectories == 20
    np.testing.assert_array_equal(prior._x, x)  # only the newest are kept
    assert prior.num_points == 20 * (HORIZON - 1)
    assert prior.gmm.num_clusters == 20 * (HORIZON - 1) // 40
    # same points and same K again: EM warm-starts where the last fit stopped
    again = prior.update(x, u)
    last = np.asarray(first.loglik)[first.num_iterations - 1]
    np.testing.assert_allclose(np.asarray(again.loglik)[0], last, rtol=1e-12)
    assert again.num_iterations < first.num_iterations
    pts = np.concatenate([x[:, :-1], u[:, :-1], x[:, 1:]], axis=2).swapaxes(0, 1)
    batched = prior.step_priors(pts)
    one = prior.eval(pts[7])
    d = 2 * NX + NU
    assert batched.mu0.shape == (HORIZON - 1, d) and batched.Phi.shape == (HORIZON - 1, d, d)
    np.testing.assert_allclose(one.mu0, batched.mu0[7], rtol=1e-12)
    np.testing.assert_allclose(one.Phi, batched.Phi[7], rtol=1e-12)
    np.testing.assert_allclose(one.m, 2.0)
    m_pts = prior.num_points
    np.testing.assert_allclose(one.n0, 2.0 * (m_pts - 2 - d) / m_pts)
    np.testing.assert_allclose(np.linalg.eigvalsh(np.asarray(one.Phi)).min() > 0, True)
    # the step's prior mean sits near the step's points
    assert np.linalg.norm(one.mu0 - pts[7].mean(0)) < np.linalg.norm(pts[7].std(0)) * 3


# --- initial state ------------------------------------------------------------


def test_initial_state_matches_numpy():
    rng = np.random.default_rng(10)
    x0 = rng.normal(size=(7, 4)) * [1.0, 2.0, 0.5, 3.0] + [1.0, -1.0, 0.0, 2.0]
    init = fit_initial_state(x0)
    np.testing.assert_allclose(init.mean, x0.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(init.cov, np.cov(x0.T, bias=True) + 1e-6 * np.eye(4), rtol=1e-12)
    diag = fit_initial_state(x0, diagonal=True, regularization=1e-3)
    np.testing.assert_allclose(diag.cov, np.diag(x0.var(axis=0) + 1e-3), rtol=1e-12)
    one = fit_initial_state(x0[:1])
    np.testing.assert_allclose(one.cov, 1e-6 * np.eye(4))


def test_initial_state_shrinks_toward_prior():
    rng = np.random.default_rng(11)
    x0 = rng.normal(size=(3, 2))
    mean, cov = np.array([5.0, -5.0]), np.diag([2.0, 0.5])
    strong = fit_initial_state(x0, NIWPrior.from_gaussian(mean, cov, 1e9), regularization=0.0)
    np.testing.assert_allclose(strong.mean, mean, rtol=1e-6)
    np.testing.assert_allclose(strong.cov, cov, rtol=1e-6, atol=1e-6)
    weak = fit_initial_state(x0, NIWPrior.from_gaussian(mean, cov, 1.0), regularization=0.0)
    expected_mean = (mean + 3 * x0.mean(axis=0)) / 4
    np.testing.assert_allclose(weak.mean, expected_mean, rtol=1e-12)
    d = x0.mean(axis=0) - mean
    expected = (cov + 3 * np.cov(x0.T, bias=True) + 0.75 * np.outer(d, d)) / 4
    np.testing.assert_allclose(weak.cov, expected, rtol=1e-12)
