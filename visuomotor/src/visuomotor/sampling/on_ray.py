"""Rollouts in parallel on Ray: one simulator per actor, on one machine or a cluster.

    sampler = RaySampler(task, workers=4)                 # starts Ray on this machine
    sampler = RaySampler(task, workers=16, address="ray://head:10001")  # or "auto"
    batch = sampler.sample(condition, controller, n, key)  # == sampling.sample(...)

The exploration noise of every rollout is drawn here, from the same key and in the same
way as `sampling.sample` draws it, and each actor applies the same controller to its
own copy of the task's simulator, so the samples are bit for bit those of serial
sampling, whatever the number of workers.
"""

from __future__ import annotations

import jax
import numpy as np

from visuomotor.controllers import LinearGaussianController
from visuomotor.envs import Rollout, Task, make_agent, rollout
from visuomotor.sampling.ray_env import import_ray
from visuomotor.sampling.serial import SampleBatch, exploration_noise


class _RolloutWorker:
    """A Ray actor holding one agent (its simulator) of the task."""

    def __init__(self, task: Task, image_size: tuple[int, int] | None = None) -> None:
        self.agent = make_agent(task, image_size=image_size)

    def rollouts(self, condition: int, gains: tuple[np.ndarray, np.ndarray, np.ndarray],
                 noises: list[np.ndarray]) -> SampleBatch:
        """One rollout per noise; only the arrays a SampleBatch keeps travel back (not
        the per-step observations), in one reply per chunk of rollouts."""
        K, k, chol = gains
        done: list[Rollout] = [
            rollout(self.agent, lambda t, obs, noise=noise: K[t] @ obs.x + k[t]
                    + chol[t] @ noise[t], condition)
            for noise in noises]
        return SampleBatch.from_rollouts(done)


class RaySampler:
    """`workers` Ray actors, each with a simulator of `task`; `sample` as `SerialSampler`."""

    def __init__(self, task: Task, workers: int, address: str | None = None,
                 image_size: tuple[int, int] | None = None) -> None:
        ray = import_ray()

        if workers < 1:
            raise ValueError(f"workers = {workers}: need at least 1 (0 means serial "
                             "sampling, without Ray)")
        self._started_ray = not ray.is_initialized()
        if self._started_ray:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        actor = ray.remote(num_cpus=1)(_RolloutWorker)
        self._actors = [actor.remote(task, image_size) for _ in range(workers)]
        self.workers = workers

    def sample(self, condition: int, controller: LinearGaussianController, n: int,
               key: jax.Array, noise_sigma: float = 2.0, noisy: bool = True) -> SampleBatch:
        ray = import_ray()

        noises = exploration_noise(key, n, controller.horizon, controller.action_dim,
                                   noise_sigma, noisy)
        gains = ray.put(tuple(np.asarray(a) for a in (controller.K, controller.k,
                                                       controller.chol)))
        # Contiguous chunks, one per actor, so the batch comes back in the noise's order.
        chunks = [chunk for chunk in np.array_split(np.arange(n), self.workers) if len(chunk)]
        futures = [actor.rollouts.remote(condition, gains, [noises[i] for i in chunk])
                   for actor, chunk in zip(self._actors, chunks, strict=False)]
        return SampleBatch.concatenate(ray.get(futures))

    def close(self) -> None:
        """Stop the actors (and Ray, if this sampler started it)."""
        ray = import_ray()

        for actor in self._actors:
            ray.kill(actor)
        self._actors = []
        if self._started_ray:
            ray.shutdown()

    def __enter__(self) -> RaySampler:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
