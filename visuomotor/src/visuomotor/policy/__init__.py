"""Neural-network policies of guided policy search: a Gaussian around any network, with
an observation-independent covariance (Section 4 of the paper), trained by supervised
learning on the controllers' actions weighted by their precisions; full-state MLPs and
the visuomotor spatial-softmax network (Section 5.1).
"""

from visuomotor.policy.gaussian import GaussianPolicy, covariance_from_precisions
from visuomotor.policy.networks import MLP
from visuomotor.policy.training import TrainingSettings, dataset_loss, fit, weighted_loss
from visuomotor.policy.vision import (
    HEADS,
    MIN_IMAGE_SIZE,
    PoseRegressor,
    SpatialSoftmax,
    VisuomotorNetwork,
)

__all__ = [
    "HEADS",
    "MIN_IMAGE_SIZE",
    "MLP",
    "GaussianPolicy",
    "PoseRegressor",
    "SpatialSoftmax",
    "TrainingSettings",
    "VisuomotorNetwork",
    "covariance_from_precisions",
    "dataset_loss",
    "fit",
    "weighted_loss",
]
