"""PILCO's long-term prediction and expected cost of a time-varying linear controller.

The state x_t ~ N(m_t, S_t); the action u_t = K_t x_t + k_t + noise (the controller's
own covariance) is jointly Gaussian with it (exactly: the controller is linear); the
GP predicts the change x_{t+1} - x_t from [x_t (the `gp_inputs` dimensions); u_t] by
moment matching, and x_{t+1} gets that change's moments plus the covariance between
the change and x_t.

The expected cost uses the task's own cost, expanded to second order around the mean
state and action: E[c] = l + 1/2 tr(lxx S_xx) + 1/2 tr(luu S_uu) + tr(lux S_ux), exact
for quadratic costs (the swimmer's) and the Gauss-Newton approximation for the
end-effector ones (PILCO's own saturating cost has a closed form, the paper's tasks'
costs do not). The end-effector points of a predicted state come from their
linearisation around the condition's latest rollouts.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.baselines.pilco.gp import GP
from visuomotor.baselines.pilco.moment_matching import predict_moments
from visuomotor.baselines.pseudo_samples import linearised_points
from visuomotor.costs import CostInputs


def propagate(gp: GP, gp_inputs: jax.Array, K, k, action_cov, x0_mean, x0_cov):
    """Moments of the joint [x_t; u_t] for t = 0..T-1: means (T, dX+dU), covariances
    (T, dX+dU, dX+dU). gp_inputs: indices into [x; u] of the GP's inputs."""
    dX = x0_mean.shape[0]

    @jax.checkpoint  # recompute each step in the backward pass: memory stays one step's
    def step(carry, params):
        m, S = carry
        K_t, k_t, cov_t = params
        mz = jnp.concatenate([m, K_t @ m + k_t])
        SK = S @ K_t.T
        Sz = jnp.block([[S, SK], [SK.T, K_t @ SK + cov_t]])
        p_mean, p_cov = mz[gp_inputs], Sz[jnp.ix_(gp_inputs, gp_inputs)]
        M, V, W = predict_moments(gp, p_mean, p_cov)
        cross = Sz[:dX][:, gp_inputs] @ W  # cov[x_t, change]
        m_next = m + M
        S_next = S + V + cross + cross.T
        return (m_next, 0.5 * (S_next + S_next.T)), (mz, Sz)

    _, (means, covs) = jax.lax.scan(step, (x0_mean, x0_cov), (K, k, action_cov))
    return means, covs


def expected_cost(cost, means, covs, dX: int, real_x, real_ee, real_ee_jac) -> jax.Array:
    """Sum over steps of the expected cost of the predicted moments (module docstring)."""
    mx, mu = means[:, :dX], means[:, dX:]
    ee, jac = linearised_points(mx[None], real_x, real_ee, real_ee_jac)
    e = cost.expand(CostInputs(mx, mu, ee[0], jac[0]))
    Sxx, Suu, Sux = covs[:, :dX, :dX], covs[:, dX:, dX:], covs[:, dX:, :dX]
    return (jnp.sum(e.l) + 0.5 * jnp.sum(e.lxx * Sxx) + 0.5 * jnp.sum(e.luu * Suu)
            + jnp.sum(e.lux * Sux))


def controller_objective(params, gp: GP, gp_inputs, action_cov, x0_mean, x0_cov, cost,
                         real_x, real_ee, real_ee_jac) -> jax.Array:
    """The expected total cost of the controller with mean params = (K, k) and the given
    action covariance, from x_0 ~ N(x0_mean, x0_cov) (what PILCO minimises)."""
    K, k = params
    means, covs = propagate(gp, gp_inputs, K, k, action_cov, x0_mean, x0_cov)
    return expected_cost(cost, means, covs, x0_mean.shape[0], real_x, real_ee, real_ee_jac)
