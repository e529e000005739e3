"""The KL step's bound, epsilon = kl_step * step_mult * T, and how step_mult adapts
(Appendix A.4 of the paper): after each step, compare the improvement its model
predicted with the one the new samples show, and grow or shrink the multiplier
(`trajopt.new_step_mult`, between `[algorithm] min_step_mult` and `max_step_mult`)."""

from __future__ import annotations

from dataclasses import dataclass

from visuomotor import trajopt
from visuomotor.algorithms.base import ConditionFit, ConditionState
from visuomotor.config import ExperimentConfig


@dataclass(frozen=True)
class StepSizeRule:
    kl_step: float
    min_step_mult: float
    max_step_mult: float
    horizon: int

    @classmethod
    def from_config(cls, config: ExperimentConfig, horizon: int) -> StepSizeRule:
        a = config.algorithm
        return cls(a.kl_step, a.min_step_mult, a.max_step_mult, horizon)

    def bound(self, cs: ConditionState, fit: ConditionFit) -> float:
        """The controllers' rule: did the last step (`cs.last`) improve as much as its
        model predicted? Adapts `cs.step_mult` and returns the bound; the first step
        uses the multiplier as it is."""
        if cs.last is None:
            return self.epsilon(cs)
        last_cost, last_dynamics, last_initial, last_controller = cs.last
        return self.adapted(cs, trajopt.improvement(
            last_controller, cs.controller, last_cost, last_dynamics, last_initial,
            fit.expansion, fit.dynamics, fit.initial))

    def adapted(self, cs: ConditionState, impr: trajopt.Improvement) -> float:
        """Scale `cs.step_mult` by how the last step's improvement came out, and return
        the new bound."""
        cs.step_mult = float(trajopt.new_step_mult(
            impr.predicted_impr, impr.actual_impr, cs.step_mult,
            self.min_step_mult, self.max_step_mult))
        return self.epsilon(cs)

    def epsilon(self, cs: ConditionState) -> float:
        return self.kl_step * cs.step_mult * self.horizon
