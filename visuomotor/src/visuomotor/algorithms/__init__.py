"""Learning algorithms: trajectory optimisation only (controllers, no policy)."""

from visuomotor.algorithms.trajectory_only import TrajectoryOptimization, task_cost

__all__ = ["TrajectoryOptimization", "task_cost"]
