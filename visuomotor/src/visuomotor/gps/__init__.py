"""Guided policy search: turning linear-Gaussian controllers into one network policy.

So far the pieces of BADMM GPS (Section 4, Appendix A.1 of the paper) that do not need
the policy's linearisation: the dual step, the nu_t schedule and the Lagrangian term of
the trajectory step's cost. The policy itself is in `visuomotor.policy`.
"""

from visuomotor.gps.badmm import ALPHA, NU_INITIAL, dual_cost, dual_step, update_nu

__all__ = ["ALPHA", "NU_INITIAL", "dual_cost", "dual_step", "update_nu"]
