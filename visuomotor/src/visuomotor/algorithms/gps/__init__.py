"""Guided policy search's learners: the loop they share (`base.GuidedPolicySearch`) and
its variants, BADMM (the paper's), mirror descent and dual gradient descent. The
mathematical pieces they call are in `visuomotor.gps`."""

from visuomotor.algorithms.gps.badmm import BADMMGPS, BADMMState
from visuomotor.algorithms.gps.base import FULLY_CONNECTED, GPSState, GuidedPolicySearch
from visuomotor.algorithms.gps.dual_gd import DualGradientGPS
from visuomotor.algorithms.gps.mdgps import MDGPS, MDGPSState

__all__ = ["BADMMGPS", "FULLY_CONNECTED", "MDGPS", "BADMMState", "DualGradientGPS",
           "GPSState", "GuidedPolicySearch", "MDGPSState"]
