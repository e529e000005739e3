"""The network alone on a condition: its mean action at every step, no controller and
no noise (how a trained policy is judged)."""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import numpy as np
from flax import nnx

from visuomotor.envs import Observation, rollout
from visuomotor.gps.observations import PolicyInputs


@functools.cache
def compiled_mean(graphdef: nnx.GraphDef):
    """The policy's mean as one compiled call per step of a rollout (eager calls of a
    CNN cost seconds each)."""
    return jax.jit(lambda params, x: nnx.merge(graphdef, params).mean(x))


def network_rollout(policy, agent, condition: int, inputs: PolicyInputs,
                    target_of: Callable[[Observation], np.ndarray | None] = lambda obs: None,
                    on_step: Callable[[int, Observation], None] | None = None):
    """Roll `policy`'s mean out on the agent's `condition`; `target_of(obs)` gives the
    target points a full-state network sees (the true ones, or a pose estimate from
    `obs.image`); `on_step(t, obs)` sees every observation (for videos)."""
    graphdef, params = nnx.split(policy)
    mean = compiled_mean(graphdef)

    def act(t, obs):
        if on_step is not None:
            on_step(t, obs)
        return np.asarray(mean(params, inputs.of_observation(obs, target_of(obs))),
                          np.float64)

    return rollout(agent, act, condition)


def network_alone(policy, agent, condition: int, inputs: PolicyInputs, task,
                  target_of: Callable[[Observation], np.ndarray | None] | None = None
                  ) -> Observation:
    """The last observation of `network_rollout` on `task`'s condition (the agent's
    task); a full-state network sees the condition's true target unless `target_of`
    says otherwise."""
    if target_of is None:
        target = inputs.target(task, condition)

        def target_of(obs):
            return target
    out = network_rollout(policy, agent, condition, inputs, target_of)
    return Observation(x=out.X[-1], ee=out.EE[-1], ee_jac=out.EE_JAC[-1],
                       condition=condition)
