"""Simulated GPS tasks on MuJoCo: `make(name, **overrides) -> Task`, `names()`,
`make_agent(task) -> Agent`.

    task = make("peg2d")                  # paper settings: T 800, dt 0.01
    task = make("peg2d", short=True)      # T 20, for tests
    task = make("peg3d", split="test")    # held-out conditions
    agent = make_agent(task, image_size=(64, 64))
    obs = agent.reset(0); obs = agent.step(u)

Overrides are Task fields (horizon, dt, substeps, gravity_compensation, cost, ...), plus
`short` (True or a horizon) and `split` ("train" or "test"). The task families (one
module each: peg, cube, swimmer, octopus, walker) register their variants on import.
"""

from __future__ import annotations

from visuomotor.envs.agent import Agent, Observation, Rollout, rollout
from visuomotor.envs.registry import make, names, register_task
from visuomotor.envs.task import Condition, CostParams, Task

# Imported for their registrations (in the order `names()` lists them).
from visuomotor.envs import peg, cube, octopus, swimmer, walker  # noqa: F401  isort: skip

__all__ = [
    "Agent",
    "Condition",
    "CostParams",
    "Observation",
    "Rollout",
    "Task",
    "make",
    "make_agent",
    "names",
    "register_task",
    "rollout",
]


def make_agent(task: Task, image_size: tuple[int, int] | None = None, camera: str | None = None):
    """The MuJoCo agent that simulates `task` (envs.mujoco_agent.MujocoAgent); with
    `image_size` its observations carry camera images of that size."""
    from visuomotor.envs.mujoco_agent import MujocoAgent  # MuJoCo loads on first use

    return MujocoAgent(task, image_size=image_size, camera=camera)
