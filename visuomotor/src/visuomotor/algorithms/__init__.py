"""Learning algorithms: trajectory optimisation only (controllers), BADMM guided policy
search (controllers and a network policy), iLQG with the true model."""

from visuomotor.algorithms.badmm_gps import BADMMGPS, MDGPS
from visuomotor.algorithms.ilqg import ILQGResult, ilqg, ilqg_reference, true_dynamics
from visuomotor.algorithms.trajectory_only import TrajectoryOptimization, task_cost

__all__ = ["BADMMGPS", "MDGPS", "ILQGResult", "TrajectoryOptimization", "ilqg", "ilqg_reference",
           "make_algorithm", "task_cost", "true_dynamics"]


def make_algorithm(config, task) -> TrajectoryOptimization:
    """The learner `config.gps.method` names."""
    methods = {"none": TrajectoryOptimization, "badmm": BADMMGPS, "mdgps": MDGPS}
    if config.gps.method not in methods:
        raise ValueError(f"gps.method = {config.gps.method!r}: choose one of "
                         f"{', '.join(methods)}")
    return methods[config.gps.method](config, task)
