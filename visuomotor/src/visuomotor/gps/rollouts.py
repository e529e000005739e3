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
                    on_step: Callable[[int, Observation], None] | None = None,
                    noise: np.ndarray | None = None):
    """Roll `policy`'s mean out on the agent's `condition`; `target_of(obs)` gives the
    target points a full-state network sees (the true ones, or a pose estimate from
    `obs.image`); `on_step(t, obs)` sees every observation (for videos). With `noise`
    (T, dU), standard normal per step, the actions are mean + chol(cov) noise_t (how
    RWR explores with the network)."""
    graphdef, params = nnx.split(policy)
    mean = compiled_mean(graphdef)
    chol = None if noise is None else np.asarray(policy.chol, np.float64)

    def act(t, obs):
        if on_step is not None:
            on_step(t, obs)
        u = np.asarray(mean(params, inputs.of_observation(obs, target_of(obs))), np.float64)
        return u if chol is None else u + chol @ noise[t]

    return rollout(agent, act, condition)


def network_alone(policy, agent, condition: int, inputs: PolicyInputs, task,
                  target_of: Callable[[Observation], np.ndarray | None] | None = None
                  ) -> Observation:
    """The last observation of `network_rollout` on `task`'s condition (the agent's
    task); a full-state network sees the condition's true target unless `target_of`
    says otherwise."""
    if target_of is None:
        target_of = inputs.true_target_of(task, condition)
    out = network_rollout(policy, agent, condition, inputs, target_of)
    return Observation(x=out.X[-1], ee=out.EE[-1], ee_jac=out.EE_JAC[-1],
                       condition=condition)


def network_evaluation(policy, inputs: PolicyInputs, task, agent, test_task=None,
                       test_agent=None) -> dict[str, list[float]]:
    """The network alone on every training condition and every held-out one (each on
    its own task: its own holes): the metrics `policy_distance`, `policy_test_distance`
    and, for tasks of travel, `policy_travelled`, `policy_test_travelled`."""
    train = [network_alone(policy, agent, c, inputs, task) for c in range(task.num_conditions)]
    test = [] if test_task is None else [
        network_alone(policy, test_agent, c, inputs, test_task)
        for c in range(test_task.num_conditions)]
    metrics = {"policy_distance": [task.distance(o) for o in train],
               "policy_test_distance": [test_task.distance(o) for o in test]}
    if task.goal == "travel":
        metrics |= {"policy_travelled": [task.travelled(o) for o in train],
                    "policy_test_travelled": [test_task.travelled(o) for o in test]}
    return metrics
