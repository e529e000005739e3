"""Short versions of the network-policy learning results (full runs: docs/benchmarks.md)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path

import pytest

from visuomotor import envs
from visuomotor.algorithms import make_algorithm
from visuomotor.config import load_config

EXPERIMENTS = Path(__file__).resolve().parents[3] / "experiments"


@pytest.mark.slow
def test_the_swimmer_network_swims_2_m_in_20_s_in_mujoco_water():
    """Two BADMM iterations from the iLQG demonstration: the network alone, without
    noise or controller, covers the 2 m goal on the training and the held-out starts.
    In MuJoCo's quadratic water (`fluid = "mujoco"`, the swimmer's fluid until
    2026-12-21): in the classic swimmer's linear drag, now the task's, the network alone
    does not keep a stroke yet (docs/benchmarks.md), so this measures the old fluid."""
    config = load_config(EXPERIMENTS / "swimmer_badmm.toml")
    task = envs.make(config.task, fluid="mujoco")
    algorithm = make_algorithm(config, task)
    state = algorithm.initial_state()
    metrics = [algorithm.iterate(state) for _ in range(2)]
    algorithm.close()
    last = metrics[-1]
    assert min(last["policy_travelled"]) >= 2.0, last["policy_travelled"]
    assert min(last["policy_test_travelled"]) >= 2.0, last["policy_test_travelled"]
    assert max(last["policy_distance"] + last["policy_test_distance"]) == 0.0
