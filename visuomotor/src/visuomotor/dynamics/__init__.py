"""Dynamics fitting: per-step linear-Gaussian regression with a NIW prior, GMM prior."""

from visuomotor.dynamics.gmm import GMMFit, GMMState, gmm_em
from visuomotor.dynamics.initial_state import fit_initial_state
from visuomotor.dynamics.linear import InitialState, LinearDynamics
from visuomotor.dynamics.prior import GMMPrior
from visuomotor.dynamics.regression import (
    DynamicsPrior,
    NIWPrior,
    condition_gaussian,
    fit_dynamics,
    fit_gaussian_niw,
)

__all__ = [
    "DynamicsPrior",
    "GMMFit",
    "GMMPrior",
    "GMMState",
    "InitialState",
    "LinearDynamics",
    "NIWPrior",
    "condition_gaussian",
    "fit_dynamics",
    "fit_gaussian_niw",
    "fit_initial_state",
    "gmm_em",
]
