"""Learning algorithms, each a `base.Learner`: trajectory optimisation only (controllers),
guided policy search (`gps`: controllers and a network policy; BADMM, mirror descent,
dual gradient descent), and the prior methods of the paper's comparison (CEM, RWR, REPS,
PILCO; CEM and RWR on networks too); iLQG with the true model beside them."""

from visuomotor.algorithms.base import Learner, TrainingState
from visuomotor.algorithms.controller_search import ControllerSearch
from visuomotor.algorithms.gps import BADMMGPS, MDGPS, DualGradientGPS, GuidedPolicySearch
from visuomotor.algorithms.ilqg import ILQGResult, ilqg
from visuomotor.algorithms.network_search import NetworkSearch
from visuomotor.algorithms.pilco import PILCO
from visuomotor.algorithms.trajectory_only import TrajectoryOptimization

__all__ = [
    "BADMMGPS",
    "GPS_LEARNERS",
    "MDGPS",
    "PILCO",
    "ControllerSearch",
    "DualGradientGPS",
    "GuidedPolicySearch",
    "ILQGResult",
    "Learner",
    "NetworkSearch",
    "TrainingState",
    "TrajectoryOptimization",
    "ilqg",
    "make_algorithm",
]


#: The learner of each `[gps] method` (config.GPSMethod lists the same names).
GPS_LEARNERS = {"none": TrajectoryOptimization, "badmm": BADMMGPS, "mdgps": MDGPS,
                "dgd": DualGradientGPS}


def make_algorithm(config, task) -> Learner:
    """The learner `config.baseline.method` names, else the one `config.gps.method` names."""
    if config.baseline.method != "none":
        if config.gps.method != "none":
            raise ValueError(f"baseline.method = {config.baseline.method!r} and gps.method = "
                             f"{config.gps.method!r}: a run is one or the other. Fix: drop "
                             "one of them.")
        if config.baseline.policy == "network":
            return NetworkSearch(config, task)
        if config.baseline.method == "pilco":
            return PILCO(config, task)
        return ControllerSearch(config, task)
    return GPS_LEARNERS[config.gps.method](config, task)
