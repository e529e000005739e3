"""The policy step's training pairs: what the network is fitted to in guided policy search
(and when CEM and RWR start on a network, to imitate the initial controllers).

BADMM's policy step (Appendix A.1 of the paper) minimises, over the network's mean mu
and covariance Sigma_pi,

    sum over conditions, samples and steps of
        -lambda_t^T mu(o_t) + nu_t KL(pi(.|o_t) || p_t(.|x_t)),

with our sign of lambda (the trajectory step minimises E_p[c + lambda_t^T u]; see
`gps.badmm`). With p_t = N(K_t x + k_t, S_t) and P_t = S_t^-1 the mean's part is, per pair,
-lambda^T mu + nu/2 (mu - m)^T P (mu - m), m = K x + k; completing the square it is
nu/2 (mu - m - S lambda / nu)^T P (mu - m - S lambda / nu) + const. So the network is
fitted to the target m + S_t lambda_t / nu_t with the weight nu_t P_t. The covariance's
part, nu_t/2 [tr(P_t Sigma) - log det Sigma], is least at Sigma^-1 = the nu-weighted mean
of the P_t (`policy.covariance_from_precisions` of the weights returned here).
The authors' code does not divide its shift by nu_t (a to-do in its comments), so it is
not this minimiser.
"""

from __future__ import annotations

from collections.abc import Sequence

import jax.numpy as jnp
import numpy as np

from visuomotor.controllers import LinearGaussianController


def controller_pairs(controllers: Sequence[LinearGaussianController], states: Sequence,
                     observations: Sequence, duals: Sequence | None = None,
                     ) -> tuple[jnp.ndarray, jnp.ndarray, jnp.ndarray]:
    """(observations, targets, weights), one row per sample and step over every condition.

    Controller c's mean action K_t x + k_t at each of its samples' states `states[c]`
    (N, T, dX), seen by the network as `observations[c]` (N, T, dO); the weight of the
    pair's squared error is the controller's precision P_t there.
    With `duals` (per condition (lambda (T, dU), nu (T,)), BADMM's): the exact minimiser
    of the policy step's Lagrangian (module docstring): targets shifted by
    S_t lambda_t / nu_t and weights nu_t P_t / mean(nu), the mean over every pair (the
    scale does not move the minimiser and keeps the loss in the units of P).
    """
    obs, targets, weights, nus = [], [], [], []
    duals = duals if duals is not None else [None] * len(controllers)
    for controller, x, o, dual in zip(controllers, states, observations, duals, strict=True):
        K, k = np.asarray(controller.K), np.asarray(controller.k)
        x, o = np.asarray(x), np.asarray(o)
        n = x.shape[0]
        precision = np.asarray(controller.inv_cov)  # (T, dU, dU)
        target = np.einsum("tux,ntx->ntu", K, x) + k[None]
        nu = np.ones(K.shape[0])
        if dual is not None:
            lam, nu = np.asarray(dual[0]), np.asarray(dual[1])
            shift = np.einsum("tij,tj->ti", np.asarray(controller.cov), lam) / nu[:, None]
            target = target + shift[None]
        obs.append(o.reshape(-1, o.shape[-1]))
        targets.append(target.reshape(-1, k.shape[-1]))
        weighted = precision * nu[:, None, None]
        weights.append(np.broadcast_to(weighted[None], (n, *weighted.shape))
                       .reshape(-1, *weighted.shape[1:]))
        nus.append(np.broadcast_to(nu[None], (n, nu.shape[0])).reshape(-1))
    weights = np.concatenate(weights) / np.mean(np.concatenate(nus))
    return (jnp.asarray(np.concatenate(obs)), jnp.asarray(np.concatenate(targets)),
            jnp.asarray(weights))
