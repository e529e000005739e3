"""Trajectory optimisation under a KL bound (Levine et al., JMLR 2016, Appendix A.4).

`optimize` solves min E[c(tau)] s.t. KL(p(tau) || p_prev(tau)) <= epsilon by a dual search
on eta around a maximum-entropy LQR backward pass on c/eta - log p_prev (`lqr`), a
forward pass of the state-action Gaussian (`forward`) and the closed-form KL (`kl`);
`step_size` adapts epsilon's multiplier from predicted vs actual improvement.
`ilqg` is iLQG as a pure optimiser over callables (rollout, linearisation, expansion).

Cost expansions are taken in absolute coordinates (x, u); one taken around a trajectory
(as `visuomotor.costs` gives it) is re-centred first with `absolute_expansion`.
"""

from visuomotor.trajopt.eta import (
    ETA_MAX,
    ETA_MIN,
    MAX_ROUNDS,
    TrajOptError,
    TrajOptResult,
    optimize,
    optimize_augmented,
    optimize_batch,
)
from visuomotor.trajopt.expansion import absolute_expansion
from visuomotor.trajopt.forward import TrajectoryMarginals, forward
from visuomotor.trajopt.kl import controller_kl_per_step, trajectory_kl
from visuomotor.trajopt.lqr import (
    BackwardResult,
    DualBackwardResult,
    QuadraticCost,
    augmented_cost,
    backward,
    lqr_backward,
    neg_log_prev,
    quadratic_cost,
    value_scale,
)
from visuomotor.trajopt.step_size import (
    Improvement,
    badmm_improvement,
    expected_cost,
    expected_cost_under_gaussian,
    improvement,
    new_step_mult,
    policy_penalty,
)

__all__ = [
    "ETA_MAX",
    "ETA_MIN",
    "MAX_ROUNDS",
    "BackwardResult",
    "DualBackwardResult",
    "Improvement",
    "QuadraticCost",
    "TrajOptError",
    "TrajOptResult",
    "TrajectoryMarginals",
    "absolute_expansion",
    "augmented_cost",
    "backward",
    "badmm_improvement",
    "controller_kl_per_step",
    "expected_cost",
    "expected_cost_under_gaussian",
    "forward",
    "improvement",
    "lqr_backward",
    "neg_log_prev",
    "new_step_mult",
    "optimize",
    "optimize_augmented",
    "optimize_batch",
    "policy_penalty",
    "quadratic_cost",
    "trajectory_kl",
    "value_scale",
]
