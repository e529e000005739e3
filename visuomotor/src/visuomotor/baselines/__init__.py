"""The prior policy search methods of the paper's comparison (Section 6, Figures 4-5).

Written here, not taken from a library: CEM, RWR and REPS over time-varying
linear-Gaussian controllers are each a weighting rule and a weighted regression
(`weights.py`, `weighted_fit.py`), and the libraries that ship them (evosax, for
instance) search one flat parameter vector per episode, not one Gaussian per time step
refitted from the states visited. The learners that use these pieces are in
`visuomotor.algorithms.controller_search`.
"""

from visuomotor.baselines.weighted_fit import fit_controller
from visuomotor.baselines.weights import (
    cem_weights,
    cost_to_go,
    kl_from_uniform,
    reps_dual,
    reps_weights,
    rwr_weights,
)

__all__ = ["cem_weights", "cost_to_go", "fit_controller", "kl_from_uniform", "reps_dual",
           "reps_weights", "rwr_weights"]
