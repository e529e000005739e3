"""The paper's visuomotor training pipeline (Section 5.2) and its baselines (Figure 9),
as one resumable command (`visuomotor pipeline`):

1. pose pretraining: images of the target in random poses; the vision layers learn to
   predict its 3-D points (`visuomotor.pose_pretraining`);
2. controllers and full-state phase: the controllers alone, then guided policy search
   with the full-state network, which sees the target's pose (one experiment file each;
   each phase starts from the previous one's controllers);
3. end to end: guided policy search with the visuomotor network, its vision layers from
   phase 1, its controllers those of phase 2; the fully connected layers are trained
   alone for the first `frozen_vision_iterations`, then everything (the last file);
4. baselines: *pose features*, phase 3 with the vision layers frozen throughout; *pose
   prediction*, phase 2's full-state network fed phase 1's pose estimate from the
   camera instead of the true pose;
5. report: every network alone on the training positions, new positions and distractor
   scenes; trials per phase (the paper's Table 4); success plot, learning curves, the
   end-to-end network's feature points over rollouts (PNG and GIF).

A phase whose output is complete is skipped, and a training run cut short is resumed,
so the command can be run again after an interruption.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import nnx

from visuomotor import envs, viz
from visuomotor.config import ExperimentConfig, PoseConfig
from visuomotor.evaluation import (
    NetworkResult,
    condition_groups,
    evaluate_network,
    success_by_group,
)
from visuomotor.gps import network_rollout
from visuomotor.gps.observations import policy_inputs
from visuomotor.policy import GaussianPolicy
from visuomotor.reproduce.pose import PoseExperiment, run_pose_experiment
from visuomotor.runs import Run

#: The methods compared, in the order of the paper's Figure 9.
METHODS = ("end_to_end", "pose_features", "pose_prediction")
#: Column names of the report where the group's name alone would not say it.
GROUP_LABELS = {"train": "training positions", "new": "new positions",
                "distractors": "the paper's distractors", "clutter": "clutter (harder)",
                "colours": "cube recoloured (harder)", "lighting": "lighting"}


@dataclass(frozen=True)
class Pipeline:
    """Where everything goes (`out`) and the experiments it runs in order: controller
    and full-state phases (at least one with [gps] network = "full_state"), then the
    end-to-end one (network = "visuomotor"). Each phase starts from the previous one's
    controllers (`initial_controller.from_run`, unless it names a run). Pose
    pretraining follows the end-to-end experiment's [pose] section unless `pose` is
    given. `end_to_end_seeds`: more runs of the end-to-end phase, one per seed, from the
    same controllers and pose model (how much of its result is the seed's)."""

    phases: tuple[ExperimentConfig, ...]
    out: Path
    pose: PoseConfig | None = None
    end_to_end_seeds: tuple[int, ...] = ()

    def __post_init__(self):
        if len(self.phases) < 2 or self.phases[-1].gps.network != "visuomotor":
            raise ValueError("give the phases in order, the last one with [gps] network = "
                             "'visuomotor' (the end-to-end phase) after at least one other")
        if not any(p.gps.network == "full_state" for p in self.phases[:-1]):
            raise ValueError("one phase before the end-to-end one needs [gps] network = "
                             "'full_state' (its network is the pose-prediction baseline)")
        tasks = {(p.task, json.dumps(p.task_options, sort_keys=True)) for p in self.phases}
        if len(tasks) > 1:
            raise ValueError(f"the phases train different tasks ({sorted(tasks)}): use one")
        names = [p.name for p in self.phases]
        if len(set(names)) < len(names):
            raise ValueError(f"two phases share a name ({names}): each needs its own run")
        problems = self.pose_settings.problems()
        if problems:
            raise ValueError("; ".join(problems))

    @property
    def pose_settings(self) -> PoseConfig:
        return self.pose or self.phases[-1].pose

    @property
    def pose_dir(self) -> Path:
        return self.out / "pose"

    @property
    def pose_model_path(self) -> Path:
        return self.pose_dir / f"pose_{self.phases[-1].gps.head}.npz"

    def configs(self) -> dict[str, ExperimentConfig]:
        """Every run by name, in order: the phases, each wired to the one before (the
        end-to-end one also to the pose model), then the pose-features baseline (the
        end-to-end phase with the vision layers frozen for every iteration)."""
        wired, previous = {}, None
        for config in self.phases:
            ic = config.initial_controller
            if previous is not None and not ic.from_run:
                config = config.replace(initial_controller=dataclasses.replace(
                    ic, from_run=str(self.out / previous)))
            if config.gps.network == "visuomotor" and not config.gps.pretrained_vision:
                config = config.replace(gps=dataclasses.replace(
                    config.gps, pretrained_vision=str(self.pose_model_path)))
            wired[config.name] = config
            previous = config.name
        last = wired[previous]
        frozen = last.replace(name=f"{last.name}_pose_features", gps=dataclasses.replace(
            last.gps, frozen_vision_iterations=last.algorithm.iterations))
        seeds = {name: last.replace(name=name, seed=s)
                 for s, name in self._other_seed_runs().items()}
        return wired | {frozen.name: frozen} | seeds

    def _other_seed_runs(self) -> dict[int, str]:
        """Each extra seed of the end-to-end phase and its run's name (the name
        `visuomotor train --seed S` gives it)."""
        last = self.phases[-1]
        return {s: f"{last.name}-seed{s}" for s in self.end_to_end_seeds if s != last.seed}

    def method_runs(self) -> dict[str, ExperimentConfig]:
        """The config of each method's network (pose prediction: the full-state one),
        then the end-to-end phase's other seeds ("end_to_end_seed<S>")."""
        configs = self.configs()
        last = self.phases[-1]
        full_state = [c for c in configs.values() if c.gps.network == "full_state"][-1]
        runs = {"end_to_end": configs[last.name],
                "pose_features": configs[f"{last.name}_pose_features"],
                "pose_prediction": full_state}
        for s, name in self._other_seed_runs().items():
            runs[f"end_to_end_seed{s}"] = configs[name]
        return runs


def run_pipeline(pipeline: Pipeline, *, progress: bool = True,
                 log: Callable[[str], None] = print) -> dict[str, Any]:
    """All phases (skipping finished ones); returns and writes `out/results.json`."""
    from visuomotor.train import train

    pipeline.out.mkdir(parents=True, exist_ok=True)
    if not pipeline.pose_model_path.exists():
        log(f"phase 1: pose pretraining -> {pipeline.pose_dir}")
        _pretrain_pose(pipeline, progress)
    for phase, config in pipeline.configs().items():
        run_path = pipeline.out / phase
        state = Run(run_path).load_checkpoint() if (run_path / "checkpoint.pkl").exists() \
            else None
        if state is None or state.iteration < config.algorithm.iterations:
            log(f"{phase}: {config.algorithm.iterations} iterations -> {run_path}")
            train(config, pipeline.out, resume=state is not None, progress=progress,
                  video=False)
    log("evaluating every network alone")
    return report(pipeline)


def _pretrain_pose(pipeline: Pipeline, progress: bool) -> None:
    last = pipeline.phases[-1]
    run_pose_experiment(PoseExperiment(
        task=last.task, out=pipeline.pose_dir, heads=(last.gps.head,),
        images=pipeline.pose_settings.images, steps=pipeline.pose_settings.steps,
        image_size=last.gps.image_size, scene_images=pipeline.pose_settings.scene_images,
        randomise=pipeline.pose_settings.randomise, seed=last.seed), progress=progress)


def evaluate_methods(pipeline: Pipeline) -> dict[str, list[NetworkResult]]:
    """Each method's final network alone on every condition."""
    from visuomotor.pose_pretraining import PoseModel

    runs = pipeline.method_runs()
    task = envs.make(pipeline.phases[-1].task, **pipeline.phases[-1].task_options)
    image_size = pipeline.phases[-1].gps.image_size
    pose_model = PoseModel.load(pipeline.pose_model_path)
    results = {}
    for method, config in runs.items():
        inputs = policy_inputs(config.gps, task)
        target_of = None
        if method == "pose_prediction":  # the target's pose from the camera
            def target_of(obs, split, c, points=inputs.target_points):
                return pose_model.predict(obs.image[None])[0][:points]
        results[method] = evaluate_network(_final_policy(pipeline.out / config.name), task,
                                           inputs, target_of=target_of,
                                           image_size=image_size)
    return results


def _final_policy(run_path: Path):
    """The run's network as of its last iteration (policy.npz: a few hundred kB, where
    the checkpoint holds the samples' images too)."""
    path = run_path / "policy.npz"
    if not path.exists():
        raise FileNotFoundError(f"{path}: no trained network. Fix: run the pipeline's "
                                "training phases first.")
    return GaussianPolicy.load(path)


def trials(pipeline: Pipeline) -> list[dict[str, Any]]:
    """Trials (rollouts) per phase: the paper's Table 4. The network-alone evaluations
    and the pose images are not counted (they need no controller: in the paper's lab
    too, the images are taken with the target placed by hand)."""
    task = envs.make(pipeline.phases[0].task, **pipeline.phases[0].task_options)
    rows = [{"phase": p.name, "iterations": p.algorithm.iterations,
             "trials": p.algorithm.iterations * p.algorithm.samples_per_condition
             * task.num_conditions} for p in pipeline.phases]
    rows.append({"phase": "total", "iterations": sum(r["iterations"] for r in rows),
                 "trials": sum(r["trials"] for r in rows)})
    return rows


def phase_seconds(pipeline: Pipeline, pose: dict[str, Any] | None) -> dict[str, float]:
    """Compute time of each phase from what it wrote (so a resumed or skipped phase
    still counts what it took): the pose heads' training (`pose`: its results.json)
    and every run's iterations."""
    seconds = {}
    if pose is not None:
        seconds["pose"] = sum(h["seconds"] for h in pose["heads"].values())
    for name in pipeline.configs():
        metrics = Run(pipeline.out / name).metrics()
        seconds[name] = metrics[-1]["wall_time"] if metrics else 0.0
    return seconds


def report(pipeline: Pipeline) -> dict[str, Any]:
    """Evaluate every method and write results.json, results.md, success.png,
    learning_curves.png and the feature-point figures to `out`."""
    start = time.perf_counter()
    results = evaluate_methods(pipeline)
    task = envs.make(pipeline.phases[-1].task, **pipeline.phases[-1].task_options)
    table = {m: success_by_group(r) for m, r in results.items()}
    pose_results = pipeline.pose_dir / "results.json"
    pose = json.loads(pose_results.read_text()) if pose_results.exists() else None
    summary = {
        "task": task.name, "image_size": pipeline.phases[-1].gps.image_size,
        "success_threshold": task.success_threshold,
        "success": {m: {g: {"successes": w, "conditions": n} for g, (w, n) in t.items()}
                    for m, t in table.items()},
        "conditions": {m: [dataclasses.asdict(r) for r in rs] for m, rs in results.items()},
        "trials": trials(pipeline), "seconds": phase_seconds(pipeline, pose)}
    if pose is not None:
        summary["pose"] = pose
    viz.plot_success(table, pipeline.out / "success.png",
                     title=f"{task.name}: the network alone, {summary['image_size']} px")
    viz.policy_success_curves(
        {name: Run(pipeline.out / name).metrics() for name in pipeline.configs()},
        pipeline.out / "learning_curves.png", task.success_threshold,
        branches=len(pipeline.phases) - 1)
    write_feature_point_figures(pipeline, task)
    summary["seconds"]["report"] = time.perf_counter() - start
    (pipeline.out / "results.json").write_text(json.dumps(summary, indent=2) + "\n")
    (pipeline.out / "results.md").write_text(markdown(summary))
    return summary


def markdown(summary: dict[str, Any]) -> str:
    """The success table and the trials table, as Markdown."""
    groups = list(next(iter(summary["success"].values())))
    labels = [GROUP_LABELS.get(g, g) for g in groups]
    lines = [f"Success of the network alone ({summary['task']}, {summary['image_size']} px, "
             f"final distance below {summary['success_threshold']} m):", "",
             "| method | " + " | ".join(labels) + " |",
             "|---|" + "---|" * len(groups)]
    for method, row in summary["success"].items():
        cells = [f"{row[g]['successes']}/{row[g]['conditions']}" for g in groups]
        lines.append(f"| {method.replace('_', ' ')} | " + " | ".join(cells) + " |")
    lines += ["", "Trials (rollouts) per phase (the paper's Table 4):", "",
              "| phase | iterations | trials |", "|---|---|---|"]
    lines += [f"| {r['phase'].replace('_', ' ')} | {r['iterations']} | {r['trials']} |"
              for r in summary["trials"]]
    if summary.get("seconds"):
        lines += ["", "Compute seconds per phase (pose: the heads' training; runs: their "
                  "iterations): " + ", ".join(f"{k.replace('_', ' ')} {v:.0f}"
                                             for k, v in summary["seconds"].items())
                  + f"; total {sum(summary['seconds'].values()) / 3600:.2f} h"]
    return "\n".join(lines) + "\n"


def write_feature_point_figures(pipeline: Pipeline, task, times=(0, 0.25, 0.5, 0.75, 1.0),
                                gif_frames: int = 40) -> None:
    """The end-to-end network's feature points on its own camera frames over a rollout
    (the paper's Figures 10 and 11): feature_points_rollout.png (rows: a training
    position, a new one, the paper's distractor scene; columns: times) and
    feature_points_rollout.gif (the same rollouts side by side)."""
    config = pipeline.method_runs()["end_to_end"]
    policy = _final_policy(pipeline.out / config.name)
    inputs = policy_inputs(config.gps, task)
    trunk = policy.network.trunk
    graphdef, state = nnx.split(trunk)
    points_of = _compiled_points(graphdef)
    size = (config.gps.image_size, config.gps.image_size)
    picks = [(task, 0)]
    if task.test_conditions:
        groups = condition_groups(task)
        for wanted in ("new", "distractors"):
            if wanted in groups:
                picks.append((task.test_split(), groups.index(wanted)))
    rows, strips = [], []
    for split, c in picks:
        agent = envs.make_agent(split, image_size=size)
        frames = []
        try:
            network_rollout(policy, agent, c, inputs,
                            on_step=lambda t, obs, frames=frames: frames.append(obs.image))
        finally:
            agent.close()
        images = np.stack(frames)
        points = np.concatenate([np.asarray(points_of(state, images[i:i + 50]))
                                 for i in range(0, len(images), 50)])
        drawn = [viz.draw_feature_points(im, p) for im, p in zip(images, points, strict=True)]
        steps = [min(len(drawn) - 1, round(f * (len(drawn) - 1))) for f in times]
        rows.append([drawn[t] for t in steps])
        every = max(1, len(drawn) // gif_frames)
        strips.append(drawn[::every])
    viz.save_image_grid(rows, pipeline.out / "feature_points_rollout.png")
    frames = [np.concatenate(row, axis=1) for row in zip(*strips, strict=True)]
    every = max(1, task.T // gif_frames)
    viz.save_gif(frames, pipeline.out / "feature_points_rollout.gif",
                 fps=max(1, round(1 / (task.dt * every))))


def _compiled_points(graphdef):
    return jax.jit(lambda state, images: nnx.merge(graphdef, state).feature_points(images))
