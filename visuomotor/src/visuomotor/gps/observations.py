"""What the network sees (its observation o), as opposed to the state x the controllers
and the dynamics see.

- Full state (the paper's simulated comparisons): o = x.
- Visuomotor (Section 5): o = [robot configuration; camera image], the configuration
  being the joint angles and velocities (x[:2 nq]) and the image the agent's rendering,
  flattened (`visuomotor.policy.vision.visual_observation`). The target (cube, hole) is
  in neither.

The network is trained on, and linearised at, o of the samples, so a `SampleBatch` of a
visuomotor run carries its images.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from visuomotor.envs import Observation
from visuomotor.sampling import SampleBatch


@dataclass(frozen=True)
class PolicyInputs:
    """o from x (and images): `config_dim` None means o = x."""

    config_dim: int | None = None
    image_size: int | None = None

    @property
    def visual(self) -> bool:
        return self.image_size is not None

    def of_batch(self, batch: SampleBatch) -> np.ndarray:
        """o of every step of every sample: (N, T, dO), float32 for images."""
        if not self.visual:
            return batch.x
        if batch.images is None:
            raise ValueError("a visuomotor policy needs the samples' camera images: make "
                             "the agent with image_size (the GPS learner does)")
        n, horizon = batch.x.shape[:2]
        config = batch.x[..., :self.config_dim].astype(np.float32)
        return np.concatenate([config, batch.images.reshape(n, horizon, -1)
                               .astype(np.float32)], axis=-1)

    def of_observation(self, obs: Observation) -> np.ndarray:
        """o of one observation (dO,)."""
        if not self.visual:
            return obs.x
        if obs.image is None:
            raise ValueError("a visuomotor policy needs camera images: make the agent "
                             "with image_size")
        return np.concatenate([np.asarray(obs.x[:self.config_dim], np.float32),
                               obs.image.reshape(-1).astype(np.float32)])
