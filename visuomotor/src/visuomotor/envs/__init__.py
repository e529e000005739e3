"""Simulated GPS tasks on MuJoCo: `make(name, **overrides) -> Task`, `names()`.

    task = make("peg2d")                  # paper settings: T 800, dt 0.01
    task = make("peg2d", short=True)      # T 20, for tests
    task = make("peg3d", split="test")    # held-out conditions
    agent = task.make_agent(image_size=(64, 64))
    obs = agent.reset(0); obs = agent.step(u)

Overrides are Task fields (horizon, dt, substeps, gravity_compensation, cost, ...), plus
`short` (True or a horizon) and `split` ("train" or "test").
"""

from __future__ import annotations

from visuomotor.envs.agent import Agent, Observation, Rollout, rollout
from visuomotor.envs.tasks import TASKS, Condition, CostParams, Task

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
    "rollout",
]


def names() -> list[str]:
    return list(TASKS)


def make(name: str, **overrides) -> Task:
    if name not in TASKS:
        raise KeyError(f"unknown task {name!r}; known: {names()}")
    short = overrides.pop("short", False)
    split = overrides.pop("split", "train")
    task = TASKS[name]()
    if split == "test":
        task = task.test_split()
    elif split != "train":
        raise ValueError(f"split must be 'train' or 'test', not {split!r}")
    if overrides:
        task = task.replace(**overrides)
    if short:
        task = task.short(20 if short is True else int(short))
    return task


def make_agent(name: str, image_size: tuple[int, int] | None = None, **overrides):
    """`make(name, **overrides).make_agent(image_size=image_size)`."""
    return make(name, **overrides).make_agent(image_size=image_size)
