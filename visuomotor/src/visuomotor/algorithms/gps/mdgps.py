"""Mirror-descent guided policy search (Montgomery & Levine 2016, the variant the same
group and most users prefer).

No duals: the trajectory step bounds the KL to the network linearised around the
condition's samples instead of to the previous controller, min E_p[c] s.t.
KL(p || pi) <= epsilon, and the policy step is a plain precision-weighted regression.
The first iteration, before the network has been trained, bounds the KL to the
previous controller. The step size follows the network's improvement, not the
controller's (`MDGPS.step_bound`).
"""

from __future__ import annotations

from dataclasses import dataclass

from visuomotor import trajopt
from visuomotor.algorithms.base import ConditionFit
from visuomotor.algorithms.gps.base import GPSState, GuidedPolicySearch
from visuomotor.controllers import LinearGaussianController


@dataclass
class MDGPSState(GPSState):
    #: Per condition: the linearised network its last trajectory step was bounded to
    #: (for the step-size rule).
    last_anchors: list[LinearGaussianController | None] | None = None


class MDGPS(GuidedPolicySearch):
    """Guided policy search by mirror descent, on one task."""

    def initial_state(self) -> MDGPSState:
        return MDGPSState(**vars(super().initial_state()))

    def step_bound(self, state: MDGPSState, c: int, fit_c: ConditionFit) -> float:
        """Mirror descent's step-size rule (as the authors' code): did the network
        improve as much as the last trajectory step predicted? previous = the network's
        last linearisation and predicted = the controller fitted to be near it, both
        under the last fit; actual = the network's new linearisation under this fit.
        Until the network has been linearised once, the controllers' rule."""
        cs, anchors = state.conditions[c], state.last_anchors
        if cs.last is None or anchors is None or anchors[c] is None:
            return self.step_size.bound(cs, fit_c)
        last_cost, last_dynamics, last_initial, _ = cs.last
        return self.step_size.adapted(cs, trajopt.improvement(
            anchors[c], cs.controller, last_cost, last_dynamics, last_initial,
            fit_c.expansion, fit_c.dynamics, fit_c.initial,
            actual_controller=self.linearize(state, c, fit_c.x)))

    def trajectory_step(self, state: MDGPSState, c: int, fit_c: ConditionFit, previous,
                        epsilon: float) -> trajopt.TrajOptResult:
        """LQR under KL(p || pi) <= epsilon, pi the network linearised around the samples
        (in the first iteration: KL(p || previous))."""
        anchor = previous
        if state.policy_steps > 0:
            anchor = self.linearize(state, c, fit_c.x)
            if state.last_anchors is None:
                state.last_anchors = [None] * self.task.num_conditions
            state.last_anchors[c] = anchor
        return trajopt.optimize(fit_c.expansion, fit_c.dynamics, fit_c.initial, anchor,
                                epsilon, state.conditions[c].eta)

    def kl_to_policy(self, state: MDGPSState, c: int, x, result) -> float:
        """The KL its trajectory step bounded: to the network linearised before this
        policy step (linearising the new one would cost a GMM fit per condition, 8 % of
        an iteration on arm7_peg); NaN in the first iteration, bounded to the previous
        controller."""
        return float(result.kl) if state.policy_steps > 1 else float("nan")
