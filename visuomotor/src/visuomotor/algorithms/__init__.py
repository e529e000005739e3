"""Learning algorithms: trajectory optimisation only (controllers), guided policy search
(controllers and a network policy: BADMM, mirror descent, dual gradient descent), iLQG
with the true model, and the prior methods of the paper's comparison (CEM, RWR, REPS,
PILCO; CEM and RWR on networks too)."""

from visuomotor.algorithms.badmm_gps import BADMMGPS, MDGPS, DualGradientGPS
from visuomotor.algorithms.ilqg import ILQGResult, ilqg
from visuomotor.algorithms.network_search import NetworkPolicySearch
from visuomotor.algorithms.pilco import PILCO
from visuomotor.algorithms.policy_search import PolicySearch
from visuomotor.algorithms.trajectory_only import TrajectoryOptimization

__all__ = [
    "BADMMGPS",
    "GPS_LEARNERS",
    "MDGPS",
    "PILCO",
    "DualGradientGPS",
    "ILQGResult",
    "NetworkPolicySearch",
    "PolicySearch",
    "TrajectoryOptimization",
    "ilqg",
    "make_algorithm",
]


#: The learner of each `[gps] method` (config.GPSMethod lists the same names).
GPS_LEARNERS = {"none": TrajectoryOptimization, "badmm": BADMMGPS, "mdgps": MDGPS,
                "dgd": DualGradientGPS}


def make_algorithm(config, task) -> TrajectoryOptimization:
    """The learner `config.baseline.method` names, else the one `config.gps.method` names."""
    if config.baseline.method != "none":
        if config.gps.method != "none":
            raise ValueError(f"baseline.method = {config.baseline.method!r} and gps.method = "
                             f"{config.gps.method!r}: a run is one or the other. Fix: drop "
                             "one of them.")
        if config.baseline.policy == "network":
            return NetworkPolicySearch(config, task)
        if config.baseline.method == "pilco":
            return PILCO(config, task)
        return PolicySearch(config, task)
    return GPS_LEARNERS[config.gps.method](config, task)
