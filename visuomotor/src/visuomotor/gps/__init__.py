"""Guided policy search: turning linear-Gaussian controllers into one network policy.

So far the pieces of BADMM GPS (Section 4, Appendix A.1 of the paper): the dual step,
the nu_t schedule, the Lagrangian term of the trajectory step's cost, and the policy's
linearisation around the samples. The policy itself is in `visuomotor.policy`.
"""

from visuomotor.gps.badmm import ALPHA, NU_INITIAL, dual_cost, dual_step, update_nu
from visuomotor.gps.linearize import linearize_policy

__all__ = ["ALPHA", "NU_INITIAL", "dual_cost", "dual_step", "linearize_policy", "update_nu"]
