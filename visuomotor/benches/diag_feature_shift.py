"""Diagnosis: do a visuomotor network's feature points stay put when only the scene
changes?

For each distractor scene of the cube's test conditions, renders the scene's test
positions at their initial state twice, plain and in the scene (same cube, same arm),
and prints how far each trunk's 32 spatial-softmax feature points move between the two
(in the softmax's [-1, 1] image coordinates: 0.1 is 5% of the image width), for the
pose-pretrained trunk and for each trained policy's; and how far the pose model's
predicted points move (cm). A feature that moves when nothing but the backdrop,
the lights or the clutter changed tracks the scene, not the task.

    MUJOCO_GL=egl uv run python visuomotor/benches/diag_feature_shift.py OUT \\
        --runs cube_end_to_end cube_end_to_end_pose_features

OUT is a `visuomotor pipeline` output folder (pose/pose_spatial_softmax.npz and the
runs' policy.npz).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from visuomotor import envs
from visuomotor.envs import make_agent
from visuomotor.policy.gaussian import GaussianPolicy
from visuomotor.pose_pretraining import PoseModel


def scene_images(task, scene: str, size: int) -> dict[str, np.ndarray]:
    """The initial images of the test conditions in `scene`, and of the same conditions
    in the plain scene."""
    shown = [c for c in task.test_conditions if c.scene == scene]
    images = {}
    for name, conditions in [("plain", [dataclasses.replace(c, scene="plain")
                                        for c in shown]), (scene, shown)]:
        agent = make_agent(task.replace(conditions=tuple(conditions), test_conditions=()),
                           image_size=(size, size))
        try:
            images[name] = np.stack([agent.reset(i).image for i in range(len(conditions))])
        finally:
            agent.close()
    return images


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("out", type=Path, help="a visuomotor pipeline output folder")
    parser.add_argument("--runs", nargs="+", default=["cube_end_to_end"],
                        help="runs under OUT whose policy.npz to compare")
    args = parser.parse_args()
    pose = PoseModel.load(args.out / "pose" / "pose_spatial_softmax.npz")
    trunks = {"pose-pretrained": pose.regressor.trunk}
    for run in args.runs:
        trunks[run] = GaussianPolicy.load(args.out / run / "policy.npz").network.trunk
    task = envs.make("arm7_cube")
    size = pose.regressor.trunk.image_size
    scenes = list(dict.fromkeys(c.scene for c in task.test_conditions if c.scene != "plain"))
    print(f"{'scene':12s} {'trunk':32s} median  features moved > 0.1 / > 0.3 (per image)")
    for scene in scenes:
        images = scene_images(task, scene, size)
        for name, trunk in trunks.items():
            plain = np.asarray(trunk.feature_points(jnp.asarray(images["plain"])))
            shown = np.asarray(trunk.feature_points(jnp.asarray(images[scene])))
            shift = np.linalg.norm(plain - shown, axis=-1)  # (images, 32)
            print(f"{scene:12s} {name:32s} {np.median(shift):6.3f}  "
                  f"{(shift > 0.1).sum(1).tolist()} / {(shift > 0.3).sum(1).tolist()}")
        moved = (pose.predict(images["plain"]) - pose.predict(images[scene])).reshape(
            len(images["plain"]), -1, 3)
        print(f"{scene:12s} {'pose model, predicted points':32s} "
              f"{np.round(100 * np.linalg.norm(moved, axis=-1).mean(-1), 2).tolist()} cm")


if __name__ == "__main__":
    main()
