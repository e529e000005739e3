"""Exact moments of a GP's prediction at a Gaussian input (Deisenroth's PILCO).

For p ~ N(m, S) and the GPs of `gp.py`, f(p) is not Gaussian, but its mean M (E,),
covariance V (E, E) and input-output covariance cov[p, f(p)] = S W (W (D, E)) have
closed forms for the squared-exponential kernel (Deisenroth 2010, Section 2.3):

    q_ai   = sf_a^2 |S L_a^-1 + I|^-1/2 exp(-1/2 nu_i^T (S + L_a)^-1 nu_i),  nu_i = p_i - m
    M_a    = beta_a^T q_a
    W_a    = (S + L_a)^-1 sum_i beta_ai q_ai nu_i
    Q_ij   = k_a(p_i, m) k_b(p_j, m) |R|^-1/2 exp(1/2 z_ij^T R^-1 S z_ij),
             R = S (L_a^-1 + L_b^-1) + I,  z_ij = L_a^-1 nu_i + L_b^-1 nu_j
    V_ab   = beta_a^T Q beta_b - M_a M_b + [a = b] (sf_a^2 - tr(inv_kernel_a Q) + sn_a^2)

(the last term adds the process noise: the prediction is of the next observation).
W rather than S W is returned because an input p that is part of a larger Gaussian z
(PILCO's state and action, some state dimensions left out of the GP) then gives
cov[z, f] = cov[z, p] W without inverting S. Everything is one JAX function, so PILCO's
policy gradient is exact.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.baselines.pilco.gp import GP


def predict_moments(gp: GP, m: jax.Array, S: jax.Array):
    """(M (E,), V (E, E), W (D, E)) of f(p), p ~ N(m (D,), S (D, D)); cov[p, f] = S W."""
    h = gp.hyper
    D = m.shape[0]
    nu = gp.inputs - m  # (n, D)
    inv_len = jnp.exp(-2 * h.log_ell)  # (E, D): diagonals of L_a^-1
    eye = jnp.eye(D)

    def mean_terms(inv_l, log_sf, beta):
        L = jnp.diag(1.0 / inv_l)
        solved = jnp.linalg.solve(S + L, nu.T).T  # (n, D): (S + L)^-1 nu_i
        _, logdet = jnp.linalg.slogdet(S * inv_l[None, :] + eye)
        q = jnp.exp(2 * log_sf - 0.5 * logdet - 0.5 * jnp.sum(nu * solved, 1))
        return beta @ q, solved.T @ (beta * q)

    M, W = jax.vmap(mean_terms)(inv_len, h.log_sf, gp.beta)  # (E,), (E, D)

    # log k_a(p_i, m) and L_a^-1 nu_i, per output
    zeta = nu[None] * inv_len[:, None, :]  # (E, n, D)
    log_k = 2 * h.log_sf[:, None] - 0.5 * jnp.sum(nu[None] * zeta, 2)  # (E, n)

    def second_moment(a, b):
        R = S * (inv_len[a] + inv_len[b])[None, :] + eye
        T = jnp.linalg.solve(R, S)  # R^-1 S, symmetric
        _, logdet = jnp.linalg.slogdet(R)
        za, zb = zeta[a], zeta[b]
        qa = log_k[a] + 0.5 * jnp.sum((za @ T) * za, 1)
        qb = log_k[b] + 0.5 * jnp.sum((zb @ T) * zb, 1)
        Q = jnp.exp(qa[:, None] + qb[None, :] + za @ T @ zb.T - 0.5 * logdet)
        trace = jnp.sum(gp.inv_kernel[a] * Q)  # tr(inv_kernel_a Q), both symmetric
        return gp.beta[a] @ Q @ gp.beta[b], trace

    # Q is symmetric in (a, b): compute the pairs a <= b only (the cost of a step).
    E = gp.output_dim
    ia, ib = np.triu_indices(E)
    upper, traces = jax.vmap(second_moment)(jnp.asarray(ia), jnp.asarray(ib))
    second = jnp.zeros((E, E)).at[ia, ib].set(upper).at[ib, ia].set(upper)
    traces = jnp.zeros(E).at[ia[ia == ib]].set(traces[ia == ib])
    V = second - jnp.outer(M, M)
    V = V + jnp.diag(jnp.exp(2 * h.log_sf) - traces + jnp.exp(2 * h.log_sn))
    return M, 0.5 * (V + V.T), W.T
