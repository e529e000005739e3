"""Pose pretraining: images of random target poses labelled with the target's points,
a regressor that learns them, and the `visuomotor pretrain-pose` command."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import jax
import numpy as np
import pytest
from flax import nnx

from visuomotor import envs
from visuomotor import pose_pretraining as pp
from visuomotor.cli import main

SIZE = 32


@pytest.fixture(scope="module")
def task():
    return envs.make("arm7_cube")


@pytest.fixture(scope="module")
def data(task):
    return pp.collect(task, 60, SIZE, seed=0)


def test_random_poses_cover_the_region_and_perturb_the_arm(task):
    conditions = pp.random_target_conditions(task, 200, seed=1, arm_noise=0.1)
    holes = np.array([c.hole_pos for c in conditions])
    train = np.array([c.hole_pos for c in task.conditions])
    assert np.all(holes >= train.min(axis=0) - 1e-12) and np.all(holes <= train.max(axis=0))
    assert np.all(holes[:, :2].std(axis=0) > 0.2 * (train.max(axis=0) - train.min(axis=0))[:2])
    arms = np.array([c.init_qpos for c in conditions]) - np.asarray(task.conditions[0].init_qpos)
    assert 0.05 < np.abs(arms).max() <= 0.1


def test_images_are_labelled_with_the_targets_points_and_reproducible(task, data):
    assert data.images.shape == (60, SIZE, SIZE, 3) and data.images.dtype == np.uint8
    assert data.poses.shape == (60, 9)
    conditions = pp.random_target_conditions(task, 60, seed=0)
    np.testing.assert_allclose(data.poses[:, :3], [c.hole_pos for c in conditions])
    again = pp.collect(task, 5, SIZE, seed=0)
    np.testing.assert_array_equal(again.images, data.images[:5])
    assert len({im.tobytes() for im in data.images}) == 60
    train, test = data.split(0.2)
    assert (len(train), len(test)) == (48, 12)
    with pytest.raises(ValueError, match="no training or no test images"):
        data.split(0.0)


def test_regression_beats_guessing_the_mean_pose(data):
    train, test = data.split(0.2)
    model = pp.train(train, "spatial_softmax", pp.PoseTrainingSettings(steps=150))
    guess = np.linalg.norm((test.poses - train.poses.mean(axis=0)).reshape(-1, 3, 3),
                           axis=-1).mean()
    assert pp.point_errors(model, test).mean() < 0.6 * guess
    assert model.losses[-20:].mean() < 0.5 * model.losses[:5].mean()


class _Interrupted(Exception):
    pass


def _interrupt_after(step: int):
    def progress(i, loss):
        if i == step:
            raise _Interrupted
    return progress


def _params(model: pp.PoseModel) -> list[np.ndarray]:
    return [np.asarray(leaf) for leaf in jax.tree.leaves(nnx.state(model.regressor))]


def test_a_training_cut_short_resumes_to_the_uninterrupted_result(data, tmp_path):
    settings = pp.PoseTrainingSettings(steps=8, seed=3)
    whole = pp.train(data, "fc", settings)
    checkpoint = tmp_path / "pose_fc.checkpoint.npz"
    with pytest.raises(_Interrupted):  # cut short in step 5, checkpointed every step
        pp.train(data, "fc", settings, progress=_interrupt_after(5), checkpoint=checkpoint,
                 checkpoint_seconds=0.0)
    resumed_steps = []
    resumed = pp.train(data, "fc", settings, checkpoint=checkpoint,
                       progress=lambda i, loss: resumed_steps.append(i))
    assert resumed_steps == [5, 6, 7]  # steps 0-4 came from the checkpoint
    np.testing.assert_array_equal(resumed.losses, whole.losses)
    for a, b in zip(_params(resumed), _params(whole), strict=True):
        np.testing.assert_array_equal(a, b)
    assert resumed.training_seconds > 0


def test_a_checkpoint_of_other_settings_or_data_is_not_resumed(data, tmp_path):
    checkpoint = tmp_path / "pose_fc.checkpoint.npz"
    with pytest.raises(_Interrupted):
        pp.train(data, "fc", pp.PoseTrainingSettings(steps=8, seed=3),
                 progress=_interrupt_after(5), checkpoint=checkpoint, checkpoint_seconds=0)
    reversed_data = pp.PoseData(data.images[::-1].copy(), data.poses[::-1].copy())
    for seed, images in [(4, data), (3, reversed_data)]:
        settings = pp.PoseTrainingSettings(steps=8, seed=seed)
        steps: list[int] = []
        model = pp.train(images, "fc", settings, checkpoint=checkpoint,
                         progress=lambda i, loss, steps=steps: steps.append(i))
        assert steps == list(range(8))  # started over
        fresh = pp.train(images, "fc", settings)
        np.testing.assert_array_equal(model.losses, fresh.losses)


def test_the_command_writes_results_plot_and_parameters(tmp_path, capsys):
    out = tmp_path / "pose"
    code = main(["pretrain-pose", "arm7_cube", "--images", "20", "--image-size", "26",
                 "--steps", "3", "--heads", "spatial_softmax,maxpool_fc", "-o", str(out),
                 "--scene-images", "3", "--quiet"])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert set(results["heads"]) == {"spatial_softmax", "maxpool_fc"}
    assert results["test_images"] == 4 and results["mean_guess_cm"] > 0
    for head in results["heads"]:
        assert (out / f"pose_{head}.npz").stat().st_size > 1000
        assert results["heads"][head]["test_cm_mean"] > 0
        # and on held-out images of every distractor scene of the cube's test conditions
        # (and plain ones: the training images are randomised)
        scenes = results["heads"][head]["scenes_cm"]
        assert list(scenes) == ["plain", "distractors", "clutter", "colours", "lighting"]
        assert all(v > 0 for v in scenes.values())
    assert results["randomise"] is True
    assert (out / "pose_errors.png").stat().st_size > 1000
    assert (out / "feature_points.png").stat().st_size > 500
    assert "spatial_softmax" in capsys.readouterr().out
    # The same command again keeps the heads already trained; other settings retrain.
    npz = out / "pose_maxpool_fc.npz"
    before = npz.stat().st_mtime_ns
    assert main(["pretrain-pose", "arm7_cube", "--images", "20", "--image-size", "26",
                 "--steps", "3", "--heads", "spatial_softmax,maxpool_fc", "-o", str(out),
                 "--scene-images", "3", "--quiet"]) == 0
    assert "maxpool_fc       kept" in capsys.readouterr().out
    assert npz.stat().st_mtime_ns == before
    assert json.loads((out / "results.json").read_text()) == results
    assert main(["pretrain-pose", "arm7_cube", "--images", "20", "--image-size", "26",
                 "--steps", "3", "--heads", "maxpool_fc", "-o", str(out), "--no-randomise",
                 "--scene-images", "0", "--quiet"]) == 0
    assert "kept" not in capsys.readouterr().out
    assert json.loads((out / "results.json").read_text())["randomise"] is False


def test_randomised_images_vary_the_scene_not_the_poses(task):
    plain = pp.collect(task, 4, SIZE, seed=2)
    randomised = pp.collect(task, 4, SIZE, seed=2, randomise=True)
    np.testing.assert_array_equal(plain.poses, randomised.poses)
    scenes = [c.scene for c in pp.random_target_conditions(task, 4, seed=2, randomise=True)]
    assert len(set(scenes)) == 4 and all(s.startswith("random:") for s in scenes)
    assert np.abs(plain.images.astype(int) - randomised.images).mean(axis=(1, 2, 3)).min() > 5


def test_the_spatial_softmax_temperature_is_learned(data):
    model = pp.train(data, "spatial_softmax", pp.PoseTrainingSettings(steps=20))
    assert float(model.regressor.trunk.softmax.log_temperature.get_value()) != 0.0


def test_scene_images_show_the_distractors_at_the_same_poses(task):
    plain = pp.collect(task, 3, SIZE, seed=5)
    clutter = pp.collect(task, 3, SIZE, seed=5, scene="clutter")
    np.testing.assert_array_equal(plain.poses, clutter.poses)
    assert np.abs(plain.images.astype(int) - clutter.images).max() > 50


def test_the_command_refuses_bad_options_with_the_fix(tmp_path, capsys):
    assert main(["pretrain-pose", "arm7_cube", "--heads", "softmax", "-o", str(tmp_path)]) == 2
    assert "unknown softmax; choose from spatial_softmax" in capsys.readouterr().err
    assert main(["pretrain-pose", "swimmer", "-o", str(tmp_path)]) == 2
    assert "no target that moves" in capsys.readouterr().err
    assert main(["pretrain-pose", "nope", "--image-size", "8", "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "task 'nope'" in err and "--image-size must be at least 25" in err
    assert main(["pretrain-pose", "arm7_cube", "--images", "5", "--scene-images", "-1",
                 "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--images must be at least 10" in err and "--scene-images must be 0 or more" in err
