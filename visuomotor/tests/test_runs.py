"""Run folders: checkpoints of older versions load by their classes' new names, or
fail with one line that says how to go on."""

from __future__ import annotations

import pickle
import subprocess
import sys
import types
from dataclasses import dataclass

import jax
import pytest

from visuomotor.algorithms.base import ConditionState, TrainingState
from visuomotor.config import from_dict
from visuomotor.runs import Run


def _pickled_under(module: str, classes: dict[str, type], make, monkeypatch) -> bytes:
    """`make()` pickled while `classes` live in a stand-in module named `module` (as
    an older visuomotor wrote them)."""
    old = types.ModuleType(module)
    for name, cls in classes.items():
        cls.__module__, cls.__qualname__ = module, name
        setattr(old, name, cls)
    monkeypatch.setitem(sys.modules, module, old)
    data = pickle.dumps(make())
    monkeypatch.delitem(sys.modules, module)
    return data


def test_a_checkpoint_naming_the_old_state_classes_loads(tmp_path, monkeypatch):
    @dataclass
    class OldCondition:
        controller: object
        eta: float = 1.0
        step_mult: float = 1.0
        prior: object = None
        last: object = None

    @dataclass
    class OldState:
        iteration: int
        conditions: list
        key: object
        samples_per_condition: int = 0
        wall_time: float = 0.0

    data = _pickled_under(
        "visuomotor.algorithms.trajectory_only",
        {"TrainingState": OldState, "ConditionState": OldCondition},
        lambda: OldState(7, [OldCondition("K", eta=3.5, step_mult=0.5)],
                         jax.random.PRNGKey(1), 35, 12.0), monkeypatch)
    (tmp_path / "checkpoint.pkl").write_bytes(data)
    state = Run(tmp_path).load_checkpoint()
    assert type(state) is TrainingState and type(state.conditions[0]) is ConditionState
    assert (state.iteration, state.samples_per_condition) == (7, 35)
    assert (state.conditions[0].eta, state.conditions[0].step_mult) == (3.5, 0.5)


def test_resuming_a_retired_gps_checkpoint_is_one_line_that_says_how_to_rerun(
        tmp_path, monkeypatch):
    config_text = 'name = "old"\ntask = "peg2d"\n[task_options]\nhorizon = 20\n'
    (tmp_path / "old.toml").write_text(config_text)
    config = from_dict({"name": "old", "task": "peg2d", "task_options": {"horizon": 20}})
    run = Run.create(tmp_path / "runs", config)

    @dataclass
    class GPSState:
        iteration: int
        duals: object = None
        last_anchors: object = None

    run.checkpoint_path.write_bytes(_pickled_under(
        "visuomotor.algorithms.badmm_gps", {"GPSState": GPSState}, lambda: GPSState(3),
        monkeypatch))
    with pytest.raises(ValueError, match="cannot be resumed"):
        run.load_checkpoint()
    out = subprocess.run([sys.executable, "-m", "visuomotor.cli", "train", "old.toml",
                          "--resume", "--quiet", "--no-video"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "rerun without --resume" in lines[0], out.stderr
    assert "runs/old/checkpoint.pkl" in lines[0]  # (relative, as the user named it)
