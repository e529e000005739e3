"""Gaussian-process dynamics for PILCO: one GP per output with a squared-exponential
kernel and a length scale per input (ARD), hyperparameters by maximum marginal
likelihood (Optax's L-BFGS).

    k_a(p, q) = sf_a^2 exp(-1/2 (p - q)^T L_a^-1 (p - q)),  L_a = diag(ell_a^2),
    y_a = f_a(p) + N(0, sn_a^2).

Written here rather than taken from GPJax or GPflow: PILCO needs the kernel's
parameters and the solved training targets (beta = (K + sn^2 I)^-1 y) in the exact form
its moment matching (`moment_matching.py`) integrates against, in the same compiled JAX
program as the policy's gradient.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from visuomotor.baselines.pilco.lbfgs import lbfgs
from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class GPHyperparameters:
    """Logs of length scales (E, D), signal sd (E,) and noise sd (E,)."""

    log_ell: jax.Array
    log_sf: jax.Array
    log_sn: jax.Array


@pytree_dataclass
class GP:
    """A fitted GP per output. inputs (n, D); beta (E, n) = (K_a + sn_a^2 I)^-1 y_a;
    inv_kernel (E, n, n) = (K_a + sn_a^2 I)^-1."""

    inputs: jax.Array
    hyper: GPHyperparameters
    beta: jax.Array
    inv_kernel: jax.Array

    @property
    def output_dim(self) -> int:
        return self.beta.shape[0]


def se_kernel(p: jax.Array, q: jax.Array, log_ell: jax.Array, log_sf: jax.Array) -> jax.Array:
    """k(p_i, q_j) for p (n, D), q (m, D), one output's log_ell (D,), log_sf ()."""
    a, b = p * jnp.exp(-log_ell), q * jnp.exp(-log_ell)
    sq = jnp.sum(a * a, 1)[:, None] + jnp.sum(b * b, 1)[None, :] - 2 * a @ b.T
    return jnp.exp(2 * log_sf - 0.5 * jnp.maximum(sq, 0.0))


def _noisy_kernel(inputs, log_ell, log_sf, log_sn):
    n = inputs.shape[0]
    return se_kernel(inputs, inputs, log_ell, log_sf) + (jnp.exp(2 * log_sn) + 1e-8) * jnp.eye(n)


def neg_log_marginal_likelihood(hyper: GPHyperparameters, inputs, targets) -> jax.Array:
    """Sum over outputs of -log p(y_a | inputs, hyperparameters), targets (n, E), plus
    PILCO's penalty on signal-to-noise ratios above 500 (else a GP on noise-free
    simulator data interpolates with an ill-conditioned kernel, and the predictive
    variance, a small difference of large terms, loses its digits)."""
    def one(log_ell, log_sf, log_sn, y):
        chol = jnp.linalg.cholesky(_noisy_kernel(inputs, log_ell, log_sf, log_sn))
        alpha = jax.scipy.linalg.cho_solve((chol, True), y)
        return (0.5 * y @ alpha + jnp.sum(jnp.log(jnp.diagonal(chol)))
                + 0.5 * y.shape[0] * jnp.log(2 * jnp.pi))

    nll = jax.vmap(one)(hyper.log_ell, hyper.log_sf, hyper.log_sn, targets.T)
    floor = jnp.maximum(0.0, (hyper.log_sf - jnp.log(500.0)) - hyper.log_sn)
    return jnp.sum(nll) + 10.0 * jnp.sum(floor ** 2)


def initial_hyperparameters(inputs, targets) -> GPHyperparameters:
    """Length scales at the inputs' spread, signal at the targets', noise a tenth of it."""
    E = targets.shape[1]
    ell = jnp.log(jnp.std(inputs, 0) + 1e-6)
    sf = jnp.log(jnp.std(targets, 0) + 1e-6)
    return GPHyperparameters(log_ell=jnp.tile(ell, (E, 1)), log_sf=sf, log_sn=sf - jnp.log(10.0))


def fit_gp(inputs, targets, steps: int = 100,
           initial: GPHyperparameters | None = None) -> GP:
    """GPs on inputs (n, D) -> targets (n, E), hyperparameters by L-BFGS from `initial`
    (default: `initial_hyperparameters`)."""
    inputs, targets = jnp.asarray(inputs), jnp.asarray(targets)
    hyper = initial_hyperparameters(inputs, targets) if initial is None else initial
    hyper = _optimise(hyper, inputs, targets, steps)
    return condition(hyper, inputs, targets)


@jax.jit
def condition(hyper: GPHyperparameters, inputs, targets) -> GP:
    """The GP of `hyper` conditioned on the data: beta and the inverse kernels."""
    def one(log_ell, log_sf, log_sn, y):
        chol = jnp.linalg.cholesky(_noisy_kernel(inputs, log_ell, log_sf, log_sn))
        inv = jax.scipy.linalg.cho_solve((chol, True), jnp.eye(inputs.shape[0]))
        return inv @ y, inv

    beta, inv = jax.vmap(one)(hyper.log_ell, hyper.log_sf, hyper.log_sn, targets.T)
    return GP(inputs=inputs, hyper=hyper, beta=beta, inv_kernel=inv)


def _optimise(hyper, inputs, targets, steps):
    params, _ = lbfgs(neg_log_marginal_likelihood, hyper, steps, inputs, targets)
    return params


@jax.jit
def predict(gp: GP, points) -> tuple[jax.Array, jax.Array]:
    """Predictive mean (m, E) and variance (m, E) of f at deterministic points (m, D)."""
    def one(log_ell, log_sf, beta, inv):
        k = se_kernel(points, gp.inputs, log_ell, log_sf)
        # (k @ inv) * k summed, not einsum("mi,ij,mj->m"): that may build (m, n, n)
        return k @ beta, jnp.exp(2 * log_sf) - jnp.sum((k @ inv) * k, axis=1)

    mean, var = jax.vmap(one)(gp.hyper.log_ell, gp.hyper.log_sf, gp.beta, gp.inv_kernel)
    return mean.T, var.T
