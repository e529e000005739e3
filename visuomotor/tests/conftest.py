"""Offscreen rendering on the CPU (Mesa EGL) for every test that renders, and one JAX
compilation cache for the session and the processes it starts (CLI subprocesses, Ray
workers), kept between sessions: a rerun loads what the last one compiled (the cube
pipeline test 101 s cold, 44 s warm). A fresh checkout starts cold, as CI does, and
gains little (the whole suite 1,766 s against 1,784 s without the cache).
`.jax-cache/` in the repository (ignored by git) unless VISUOMOTOR_JAX_CACHE says
otherwise; the demonstrations `cached_demonstration` keeps go under it too."""

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
REPOSITORY = Path(__file__).resolve().parents[2]
os.environ.setdefault("VISUOMOTOR_JAX_CACHE", str(REPOSITORY / ".jax-cache"))
# Demonstrations made by the tests stay out of the user's cache.
os.environ.setdefault("VISUOMOTOR_DEMONSTRATION_CACHE",
                      str(REPOSITORY / ".jax-cache" / "demonstrations"))

from visuomotor import compilation_cache  # noqa: E402  (after the environment is set)

compilation_cache.enable()


def _numpy_step_cost(task, ee, u, condition, x=None) -> float:
    """An independent numpy evaluation of a task's per-step cost c(x_t, u_t) (the
    envs.CostParams formula; x is needed only by tasks with a state cost), the oracle
    the JAX costs are checked against."""
    c = task.cost
    if c.penalty not in ("l12", "log"):
        raise ValueError(f"unknown penalty {c.penalty!r}")
    u = np.asarray(u, dtype=np.float64)
    total = 0.5 * c.wu * float(u @ u)
    if c.wp > 0:
        d = task.ee_weights() * (np.asarray(ee) - task.target(condition))
        d2 = float(d @ d)
        if c.penalty == "l12":
            total += c.wp * (0.5 * c.l2 * d2 + c.l1 * np.sqrt(c.alpha + d2))
        else:
            total += c.wp * (c.l2 * d2 + c.log * np.log(c.alpha + d2))
    if c.state_weights:
        if x is None:
            raise ValueError(f"task {task.name!r} has a state cost: pass x")
        z = np.asarray(x, dtype=np.float64) - np.asarray(c.state_target)
        total += 0.5 * float(np.asarray(c.state_weights) @ (z * z))
    return total


@pytest.fixture
def numpy_step_cost():
    """`numpy_step_cost(task, ee, u, condition, x=None)`: the reference per-step cost."""
    return _numpy_step_cost
