"""Guided policy search with the simpler dual gradient descent formulation the paper
used for its simulated network results (Section 6.1; Levine & Abbeel 2014).

The constraint is KL(p || pi) at every step, with one multiplier nu_t per step and no
multiplier on the actions' means (lambda stays 0). So the trajectory step is BADMM's
with lambda = 0 (min E_p[c] + nu_t KL_t(p || pi) under the bound on KL(p || p_prev)),
and the policy step minimises sum nu_t KL(pi || p_t) (weights nu_t P_t): both BADMM's,
which is why this variant extends it. Only the dual step differs: gradient ascent on
the multipliers, nu_t <- max(0, nu_t + `[gps] dgd_step` KL_t(p || pi)) (the authors'
code's "standard DGD step", its default step 10).
"""

from __future__ import annotations

import jax.numpy as jnp

from visuomotor import trajopt
from visuomotor.algorithms.gps.badmm import BADMMGPS, BADMMState


class DualGradientGPS(BADMMGPS):
    """Guided policy search by dual gradient descent on the per-step KL constraint."""

    def dual_step(self, state: BADMMState, c: int, x, result, update_nu: bool = True) -> None:
        if not update_nu:
            return  # its only duals are the nu_t
        cs, (lam, nu) = state.conditions[c], state.duals[c]
        kl = trajopt.controller_kl_per_step(cs.controller, self.linearize(state, c, x),
                                            result.mu, result.sigma)
        state.duals[c] = (lam, jnp.maximum(nu + self.config.gps.dgd_step * kl, 0.0))
