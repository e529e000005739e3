"""Learning algorithms: trajectory optimisation only (controllers, no policy)."""

from visuomotor.algorithms.ilqg import ILQGResult, ilqg, ilqg_reference, true_dynamics
from visuomotor.algorithms.trajectory_only import TrajectoryOptimization, task_cost

__all__ = ["ILQGResult", "TrajectoryOptimization", "ilqg", "ilqg_reference", "task_cost",
           "true_dynamics"]
