"""Pose pretraining as the paper's experiment (Section 6.3): images of random target
poses rendered and labelled (in randomised scenes unless `randomise` is off), one pose
regressor trained per head, each scored on held-out images, on plain ones and on images
of the distractor scenes; `visuomotor pretrain-pose` and the pipeline's first phase.
Writes pose_<head>.npz (the vision layers the end-to-end phase starts from),
results.json, pose_errors.png and feature_points.png under `out`.

Each head's result is written as soon as it is trained: run the same experiment again
and the heads already done (same settings, their .npz present) are kept, not retrained,
and a head cut short resumes from its checkpoint (pose_<head>.checkpoint.npz, written
every 10 minutes): at 240 px a head takes hours of one core."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from visuomotor import envs
from visuomotor import pose_pretraining as pp
from visuomotor.config import PoseConfig
from visuomotor.files import replacing
from visuomotor.policy.vision import HEADS, MIN_IMAGE_SIZE, parameter_count
from visuomotor.viz import feature_point_figure, plot_pose_errors


@dataclass(frozen=True)
class PoseExperiment:
    """What to render and train: `heads` None means every head."""

    task: str
    out: Path
    heads: tuple[str, ...] | None = None
    images: int = PoseConfig.images
    steps: int = PoseConfig.steps
    image_size: int = 64
    scene_images: int = PoseConfig.scene_images
    randomise: bool = PoseConfig.randomise
    seed: int = 0

    @property
    def chosen_heads(self) -> tuple[str, ...]:
        return HEADS if self.heads is None else self.heads

    def problems(self) -> list[str]:
        """Everything wrong with the settings, each with its fix (empty: good to run)."""
        problems = []
        unknown = [h for h in self.chosen_heads if h not in HEADS]
        if unknown:
            problems.append(f"--heads: unknown {', '.join(unknown)}; choose from "
                            f"{', '.join(HEADS)} or all")
        if self.task not in envs.names():
            problems.append(f"task {self.task!r}: choose one of {', '.join(envs.names())}")
        elif envs.make(self.task).hole_body is None:
            problems.append(f"task {self.task!r} has no target that moves (pick a task whose "
                            "conditions place a target, e.g. arm7_cube)")
        problems += PoseConfig(self.images, self.steps, self.scene_images,
                               self.randomise).problems(
            name=lambda key: "--" + key.replace("_", "-"))
        if self.image_size < MIN_IMAGE_SIZE:
            problems.append(f"--image-size must be at least {MIN_IMAGE_SIZE} (the convolutions "
                            "need it)")
        return problems


def _print(message: str) -> None:
    print(message, flush=True)


def run_pose_experiment(experiment: PoseExperiment, *, progress: bool = True,
                        log: Callable[[str], None] = _print) -> dict[str, Any]:
    """Render, train every head, score, write the files (module docstring); returns what
    results.json holds."""
    problems = experiment.problems()
    if problems:
        raise ValueError("; ".join(problems))
    e = experiment
    task = envs.make(e.task)
    out = Path(e.out)
    out.mkdir(parents=True, exist_ok=True)

    with tqdm(total=e.images, desc="rendering", unit="image", disable=not progress) as bar:
        data = pp.collect(task, e.images, e.image_size, seed=e.seed, randomise=e.randomise,
                          progress=lambda i: bar.update())
    train_data, test_data = data.split(0.2)
    # Held-out images in each distractor scene of the task's test conditions, and plain
    # ones where training is randomised (never trained on): how the heads generalise.
    scenes = list(dict.fromkeys(c.scene for c in task.test_conditions if c.scene != "plain"))
    if e.randomise:
        scenes.insert(0, "plain")
    scene_data = {}
    if e.scene_images:
        for k, scene in enumerate(scenes):
            scene_data[scene] = pp.collect(task, e.scene_images, e.image_size,
                                           seed=e.seed + 1 + k, scene=scene)
    guess = np.linalg.norm((test_data.poses - train_data.poses.mean(axis=0))
                           .reshape(len(test_data), -1, 3), axis=-1).mean()
    results = {"task": e.task, "images": e.images, "image_size": e.image_size,
               "steps": e.steps, "seed": e.seed, "randomise": e.randomise,
               "test_images": len(test_data),
               "scene_images": e.scene_images if scene_data else 0,
               "mean_guess_cm": 100 * float(guess), "heads": {}}
    done = _finished_heads(out, results)
    for head in e.chosen_heads:
        if head in done:
            results["heads"][head] = done[head]
            log(f"{head:16s} kept from {out / 'results.json'} (already trained)")
            continue
        checkpoint = out / f"pose_{head}.checkpoint.npz"
        with tqdm(total=e.steps, desc=head, unit="step", disable=not progress) as bar:
            model = pp.train(train_data, head, pp.PoseTrainingSettings(steps=e.steps,
                                                                        seed=e.seed),
                             progress=lambda i, loss: bar.update(i + 1 - bar.n),
                             checkpoint=checkpoint)
        scoring_start = time.perf_counter()
        test_err, train_err = pp.point_errors(model, test_data), pp.point_errors(model,
                                                                                train_data)
        with replacing(out / f"pose_{head}.npz") as partial:
            model.save(partial)
        checkpoint.unlink(missing_ok=True)
        if head == "spatial_softmax":  # where its 32 feature points go on 4 test images
            shown = test_data.images[:4]
            feature_point_figure(shown, np.asarray(model.regressor.trunk.feature_points(
                shown)), out / "feature_points.png")
        scene_errors = {scene: pp.point_errors(model, d) for scene, d in scene_data.items()}
        results["heads"][head] = {
            "test_cm_mean": 100 * float(test_err.mean()),
            "test_cm_std": 100 * float(test_err.std()),
            "train_cm_mean": 100 * float(train_err.mean()),
            "parameters": parameter_count(model.regressor),
            "scenes_cm": {scene: 100 * float(err.mean()) for scene, err in scene_errors.items()},
            "scenes_cm_std": {scene: 100 * float(err.std())
                              for scene, err in scene_errors.items()},
            # training over every session (a head cut short and resumed), then scoring
            "seconds": model.training_seconds + time.perf_counter() - scoring_start}
        _write_results(out, results)
        in_scenes = "".join(f", {s} {v:.2f}" for s, v in
                            results["heads"][head]["scenes_cm"].items())
        log(f"{head:16s} test {100 * test_err.mean():.2f} +- {100 * test_err.std():.2f} cm"
            f"  (train {100 * train_err.mean():.2f} cm{in_scenes})")
    _write_results(out, results)
    plot_pose_errors(results, out / "pose_errors.png")
    log(f"{out}: results.json, pose_errors.png; guessing the mean pose: "
        f"{results['mean_guess_cm']:.2f} cm")
    return results


_SETTINGS = ("task", "images", "image_size", "steps", "seed", "randomise", "scene_images")


def _finished_heads(out: Path, results: dict[str, Any]) -> dict[str, Any]:
    """The heads an earlier run of the same settings trained and saved under `out`."""
    path = out / "results.json"
    if not path.exists():
        return {}
    earlier = json.loads(path.read_text())
    if any(earlier.get(key) != results[key] for key in _SETTINGS):
        return {}
    return {head: r for head, r in earlier.get("heads", {}).items()
            if (out / f"pose_{head}.npz").exists()}


def _write_results(out: Path, results: dict[str, Any]) -> None:
    """results.json, replaced whole (never half written)."""
    with replacing(out / "results.json") as partial:
        partial.write_text(json.dumps(results, indent=2) + "\n")
