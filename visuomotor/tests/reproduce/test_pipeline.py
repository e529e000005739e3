"""The visuomotor pipeline (Section 5.2) and its parts: the full-state network's view of
the target, starting a phase from another run's controllers, pose models that round-trip
into a policy's vision layers, training the fully connected layers alone, and the whole
pipeline on a tiny cube (slow-marked smoke run)."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
from flax import nnx

from visuomotor import envs
from visuomotor import pose_pretraining as pp
from visuomotor.algorithms import TrajectoryOptimization
from visuomotor.algorithms.gps import FULLY_CONNECTED
from visuomotor.config import PoseConfig, from_dict
from visuomotor.evaluation import condition_groups
from visuomotor.gps.observations import policy_inputs
from visuomotor.policy import GaussianPolicy, TrainingSettings, fit
from visuomotor.reproduce.pipeline import METHODS, Pipeline, run_pipeline
from visuomotor.runs import Run
from visuomotor.train import train

SIZE = 32
SHORT = {"short": 6}


def _config(name, iterations=1, **gps):
    return from_dict({"name": name, "task": "arm7_cube", "task_options": SHORT,
                      "algorithm": {"iterations": iterations, "samples_per_condition": 2},
                      "gps": gps})


def _arrays(module):
    return {str(k): np.asarray(v) for k, v in
            nnx.traversals.flatten_mapping(nnx.to_pure_dict(nnx.state(module))).items()}


def test_the_full_state_network_sees_the_block_relative_to_the_hole():
    task = envs.make("arm7_cube", **SHORT)
    inputs = policy_inputs(_config("fs", method="badmm", network="full_state").gps, task)
    assert (inputs.config_dim, inputs.target_points) == (14, 9)
    obs = envs.make_agent(task).reset(4)
    target = task.target(4)[:9]
    o = inputs.of_observation(obs, target)
    np.testing.assert_allclose(o[14:23], obs.x[14:23] - target)
    np.testing.assert_array_equal(np.delete(o, range(14, 23)), np.delete(obs.x, range(14, 23)))
    with pytest.raises(ValueError, match="relative to the target"):
        inputs.of_observation(obs)
    with pytest.raises(ValueError, match="needs a task with a target"):
        policy_inputs(_config("fs", network="full_state").gps, envs.make("swimmer"))


def test_the_visuomotor_network_sees_the_papers_configuration_never_the_target():
    """Section 5.1: joint angles, the end effector's 3 points and the velocities of both
    (32-D on the 7-DoF arm), then the image; the points are the arm's, not relative to
    the cube, so two cube positions give the same configuration."""
    task = envs.make("arm7_cube", **SHORT)
    inputs = policy_inputs(_config("e2e", network="visuomotor", image_size=SIZE).gps, task)
    assert inputs.config_dim == 32 == task.dX and not inputs.needs_target
    agent = envs.make_agent(task, image_size=(SIZE, SIZE))
    near, far = agent.reset(0), agent.reset(8)
    agent.close()
    o_near, o_far = inputs.of_observation(near), inputs.of_observation(far)
    np.testing.assert_allclose(o_near[:32], near.x.astype(np.float32))
    np.testing.assert_allclose(o_near[14:23], near.ee[:9].astype(np.float32))  # the points
    np.testing.assert_array_equal(o_near[:32], o_far[:32])
    assert not np.array_equal(o_near[32:], o_far[32:])  # only the image tells them apart


@pytest.mark.slow
def test_a_phase_starts_from_another_runs_controllers(tmp_path):
    first = train(_config("first"), tmp_path, progress=False, video=False)
    then = _config("then").replace(initial_controller=dataclasses.replace(
        _config("then").initial_controller, from_run=str(first.path)))
    task = envs.make("arm7_cube", **SHORT)
    state = TrajectoryOptimization(then, task).initial_state()
    saved = first.load_checkpoint()
    assert state.iteration == 0 and len(state.conditions) == 9
    for cs, old in zip(state.conditions, saved.conditions, strict=True):
        np.testing.assert_array_equal(cs.controller.K, old.controller.K)
        assert cs.step_mult == old.step_mult and cs.prior is not None
    with pytest.raises(ValueError, match="do not fit task"):
        TrajectoryOptimization(then, envs.make("arm7_cube", short=7)).initial_state()
    missing = then.replace(initial_controller=dataclasses.replace(
        then.initial_controller, from_run=str(tmp_path / "nowhere")))
    with pytest.raises(FileNotFoundError, match=r"no checkpoint\.pkl"):
        TrajectoryOptimization(missing, task).initial_state()


def test_pose_models_round_trip_into_the_policys_vision_layers(tmp_path):
    task = envs.make("arm7_cube")
    data = pp.collect(task, 12, SIZE, seed=0)
    model = pp.train(data, settings=pp.PoseTrainingSettings(steps=3))
    model.save(tmp_path / "pose.npz")
    loaded = pp.PoseModel.load(tmp_path / "pose.npz")
    np.testing.assert_allclose(loaded.predict(data.images), model.predict(data.images),
                               rtol=1e-5, atol=1e-6)
    policy = GaussianPolicy.visuomotor(SIZE, 14, 7, seed=3)
    pp.load_pretrained_vision(policy, tmp_path / "pose.npz")
    pretrained = _arrays(model.regressor.trunk)
    assert _arrays(policy.network.trunk).keys() == pretrained.keys()
    for key, value in _arrays(policy.network.trunk).items():
        np.testing.assert_array_equal(value, pretrained[key])
    with pytest.raises(ValueError, match="pretrain with the policy's image size"):
        pp.load_pretrained_vision(GaussianPolicy.visuomotor(SIZE + 8, 14, 7),
                                  tmp_path / "pose.npz")
    with pytest.raises(FileNotFoundError, match="run visuomotor pretrain-pose"):
        pp.PoseModel.load(tmp_path / "absent.npz")


def test_frozen_vision_trains_the_fully_connected_layers_alone():
    policy = GaussianPolicy.visuomotor(SIZE, 14, 7)
    rng = np.random.default_rng(0)
    obs = np.concatenate([rng.normal(size=(40, 14)),
                          rng.integers(0, 255, (40, SIZE * SIZE * 3))], axis=1)
    targets, precisions = rng.normal(size=(40, 7)), np.broadcast_to(np.eye(7), (40, 7, 7))
    trunk, mlp = _arrays(policy.network.trunk), _arrays(policy.network.mlp)
    fit(policy, obs, targets, precisions, TrainingSettings(steps=5), trainable=FULLY_CONNECTED)
    for key, value in _arrays(policy.network.trunk).items():
        np.testing.assert_array_equal(value, trunk[key])
    assert any(np.abs(v - mlp[k]).max() > 0 for k, v in _arrays(policy.network.mlp).items())
    fit(policy, obs, targets, precisions, TrainingSettings(steps=5))
    assert any(np.abs(v - trunk[k]).max() > 0 for k, v in _arrays(policy.network.trunk).items())


def test_held_out_conditions_are_grouped_by_what_changed():
    groups = condition_groups(envs.make("arm7_cube"))
    assert groups == (["new"] * 4 + ["distractors"] * 3 + ["clutter"] * 3 + ["colours"] * 3
                      + ["lighting"] * 3)


def test_pipelines_that_cannot_run_are_refused(tmp_path):
    ctrl = _config("ctrl")
    fs = _config("fs", method="badmm", network="full_state")
    e2e = _config("e2e", method="badmm", network="visuomotor", image_size=SIZE)
    for phases, message in (((ctrl, fs), "the last one with"),
                            ((ctrl, e2e), "network = 'full_state'"),
                            ((fs, e2e.replace(name="fs")), "share a name"),
                            ((fs, e2e.replace(task_options={})), "different tasks")):
        with pytest.raises(ValueError, match=message):
            Pipeline(phases, tmp_path)


@pytest.mark.slow
def test_the_pipeline_runs_every_phase_and_reports_every_method(tmp_path):
    """The small-image smoke run of the whole cube experiment (T 6, 32 px)."""
    phases = (_config("ctrl"),
              _config("fs", method="badmm", network="full_state", hidden=[16],
                      train_steps=20),
              _config("e2e", iterations=2, method="badmm", network="visuomotor",
                      image_size=SIZE, hidden=[16], train_steps=10,
                      frozen_vision_iterations=1))
    pipeline = Pipeline(phases, tmp_path, PoseConfig(images=20, steps=5, scene_images=2))
    summary = run_pipeline(pipeline, progress=False, log=lambda message: None)

    configs = pipeline.configs()
    assert list(configs) == ["ctrl", "fs", "e2e", "e2e_pose_features"]
    assert configs["e2e"].initial_controller.from_run == str(tmp_path / "fs")
    assert configs["e2e"].gps.pretrained_vision == str(tmp_path / "pose" /
                                                       "pose_spatial_softmax.npz")
    assert configs["e2e_pose_features"].gps.frozen_vision_iterations == 2
    written = json.loads((tmp_path / "results.json").read_text())
    assert written["success"] == summary["success"]
    assert list(written["success"]) == list(METHODS)
    for method in METHODS:
        counts = {g: v["conditions"] for g, v in written["success"][method].items()}
        assert counts == {"train": 9, "new": 4, "distractors": 3, "clutter": 3,
                          "colours": 3, "lighting": 3}
        assert len(written["conditions"][method]) == 25
    assert [r["trials"] for r in written["trials"]] == [18, 18, 36, 72]
    for name in ("results.md", "success.png", "learning_curves.png",
                 "feature_points_rollout.png", "feature_points_rollout.gif"):
        assert (tmp_path / name).stat().st_size > 0
    # The network trained on images, evaluated alone on every scene each iteration.
    for m in Run(tmp_path / "e2e").metrics():
        assert len(m["policy_distance"]) == 9 and len(m["policy_test_distance"]) == 16
        assert np.all(np.isfinite(m["policy_distance"] + m["policy_test_distance"]))
    # Pose features: the vision layers are the pretrained ones to the end; end to end
    # trained them in its second iteration.
    pose = _arrays(pp.PoseModel.load(pipeline.pose_model_path).regressor.trunk)
    frozen = _arrays(Run(tmp_path / "e2e_pose_features").load_checkpoint().policy.network.trunk)
    trained = _arrays(Run(tmp_path / "e2e").load_checkpoint().policy.network.trunk)
    assert all(np.array_equal(frozen[k], pose[k]) for k in pose)
    assert not all(np.array_equal(trained[k], pose[k]) for k in pose)
    # Run again: every phase is complete, nothing is retrained.
    stamps = {p: (tmp_path / p / "checkpoint.pkl").stat().st_mtime_ns for p in configs}
    run_pipeline(pipeline, progress=False, log=lambda message: None)
    assert stamps == {p: (tmp_path / p / "checkpoint.pkl").stat().st_mtime_ns
                      for p in configs}


def test_more_seeds_of_the_end_to_end_phase_start_where_seed_0_does(tmp_path):
    phases = (_config("ctrl"), _config("fs", method="badmm", network="full_state"),
              _config("e2e", method="badmm", network="visuomotor", image_size=SIZE))
    pipeline = Pipeline(phases, tmp_path, end_to_end_seeds=(0, 1, 2))
    configs = pipeline.configs()
    assert list(configs) == ["ctrl", "fs", "e2e", "e2e_pose_features", "e2e-seed1",
                             "e2e-seed2"]  # seed 0 is the phase itself
    for name in ("e2e-seed1", "e2e-seed2"):
        assert configs[name].seed == int(name[-1])
        assert configs[name].replace(name="e2e", seed=0) == configs["e2e"]
    assert list(pipeline.method_runs()) == [*METHODS, "end_to_end_seed1", "end_to_end_seed2"]


def test_the_pipeline_command_refuses_too_few_pose_images(tmp_path, capsys):
    from visuomotor.cli import main

    experiments = Path(__file__).resolve().parents[2] / "experiments"
    phases = [str(experiments / f"cube_{p}.toml") for p in ("controllers", "full_state",
                                                           "end_to_end")]
    assert main(["pipeline", *phases, "--pose-images", "5", "--out", str(tmp_path)]) == 2
    assert "--pose-images must be at least 10" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # refused before anything ran
