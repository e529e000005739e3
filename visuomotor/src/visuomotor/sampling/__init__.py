"""Rollouts of linear-Gaussian controllers on any `Agent`: in this process
(`SerialSampler`, `sample`) or on Ray actors, one simulator each, on this machine or a
cluster (`RaySampler`); the samples are the same bit for bit either way, because the
exploration noise of every rollout is drawn up front from the same key."""

from visuomotor.sampling.on_ray import RaySampler
from visuomotor.sampling.serial import (
    SampleBatch,
    SerialSampler,
    controller_policy,
    exploration_noise,
    sample,
)

__all__ = ["RaySampler", "SampleBatch", "SerialSampler", "controller_policy",
           "exploration_noise", "sample"]
