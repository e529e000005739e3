"""Pose pretraining of the vision layers (Section 5.2 of the paper, the first phase of
training a visuomotor policy): camera images of the target in random poses, labelled
with the target's 3-D points, and a `PoseRegressor` (the vision trunk with a linear
read-out) trained to predict them. The same data compares the four heads of Section 6.3
(the paper's Table 3: spatial softmax with feature points best).

The target's points are the task's target end-effector points (where the held object's
points go: for the cube, the hole's bottom, and above it the block's top and corner), so
the pretrained layers learn features that locate what the controllers aim at. The arm is
put in a random configuration around its start in every image, so the network has to
ignore it. With `randomise` (the default) every image is also in its own randomised scene
(`visuomotor.envs.scenes`: colours of everything but the target, materials, lights,
clutter kept 10 cm from the target): the variety of the paper's real pretraining images,
where nothing but the target says where the target is (domain randomisation).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from visuomotor.envs import Condition, Task, make_agent
from visuomotor.envs.scenes import random_scene
from visuomotor.files import replacing
from visuomotor.policy.flat_state import fill, flat_arrays
from visuomotor.policy.vision import PoseRegressor


@dataclass(frozen=True)
class PoseData:
    """images (n, S, S, 3) uint8; poses (n, 3P) the target's points in metres."""

    images: np.ndarray
    poses: np.ndarray

    def __len__(self) -> int:
        return len(self.images)

    def split(self, test_fraction: float) -> tuple[PoseData, PoseData]:
        """(train, test): the last `test_fraction` of the images held out."""
        n_test = round(len(self) * test_fraction)
        if not 0 < n_test < len(self):
            raise ValueError(f"test_fraction {test_fraction} of {len(self)} images leaves "
                             "no training or no test images")
        cut = len(self) - n_test
        return (PoseData(self.images[:cut], self.poses[:cut]),
                PoseData(self.images[cut:], self.poses[cut:]))


def random_target_conditions(task: Task, n: int, seed: int = 0,
                             arm_noise: float = 0.15, scene: str = "plain",
                             randomise: bool = False) -> list[Condition]:
    """`n` conditions with the target uniform over the box its training positions span
    and the arm at its start plus uniform noise of +-`arm_noise` rad per joint, in
    `scene` (`visuomotor.envs.scenes`), or with `randomise` each in its own randomised
    scene."""
    rng = np.random.default_rng(seed)
    holes = np.array([c.hole_pos for c in task.conditions])
    low, high = holes.min(axis=0), holes.max(axis=0)
    start = np.asarray(task.conditions[0].init_qpos)
    conditions = []
    for _ in range(n):
        hole = tuple(rng.uniform(low, high))
        qpos = tuple(start + rng.uniform(-arm_noise, arm_noise, start.shape))
        # Drawn even when unused, so that poses do not depend on `randomise`.
        scene_seed = int(rng.integers(2**31))
        conditions.append(dataclasses.replace(
            task.conditions[0], hole_pos=hole, init_qpos=qpos,
            scene=random_scene(scene_seed) if randomise else scene))
    return conditions


def collect(task: Task, n: int, image_size: int, seed: int = 0, arm_noise: float = 0.15,
            progress: Callable[[int], None] | None = None, scene: str = "plain",
            randomise: bool = False) -> PoseData:
    """`n` rendered images of random target poses (`random_target_conditions`, in
    `scene` or randomised scenes) and the target's points in each; `progress(i)` after
    each image."""
    conditions = random_target_conditions(task, n, seed, arm_noise, scene, randomise)
    sampler = task.replace(conditions=tuple(conditions), test_conditions=())
    agent = make_agent(sampler, image_size=(image_size, image_size))
    images = np.empty((n, image_size, image_size, 3), np.uint8)
    poses = np.empty((n, 3 * task.num_points))
    try:
        for i in range(n):
            images[i] = agent.reset(i).image
            poses[i] = sampler.target(i)[:3 * task.num_points]
            if progress is not None:
                progress(i)
    finally:
        agent.close()
    return PoseData(images, poses)


@dataclass(frozen=True)
class PoseTrainingSettings:
    steps: int = 2000
    batch_size: int = 25
    learning_rate: float = 1e-3
    seed: int = 0


@dataclass
class PoseModel:
    """A trained regressor and the pose standardisation it was trained with."""

    regressor: PoseRegressor
    pose_mean: np.ndarray
    pose_scale: np.ndarray
    losses: np.ndarray
    training_seconds: float = 0.0  # over all sessions of a resumed training; not saved

    def save(self, path) -> None:
        """The regressor's parameters, its architecture and the pose standardisation,
        as `.npz` (`load` reads it back)."""
        trunk = self.regressor.trunk
        spec = {"image_size": trunk.image_size, "head": trunk.head,
                "pose_dim": int(self.pose_mean.shape[0]),
                "filters": [c.out_features for c in trunk.convs]}
        np.savez(path, **flat_arrays(self.regressor), __pose_mean__=self.pose_mean,
                 __pose_scale__=self.pose_scale, __losses__=self.losses,
                 __spec__=np.array(json.dumps(spec)))

    @classmethod
    def load(cls, path) -> PoseModel:
        """A model written by `save`."""
        path = Path(path)
        try:
            data = dict(np.load(path))
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: no pose model there. Fix: run visuomotor "
                                    "pretrain-pose first, or correct the path.") from None
        if "__spec__" not in data:
            raise ValueError(f"{path}: not a pose model written by PoseModel.save (no "
                             "architecture recorded). Fix: run visuomotor pretrain-pose "
                             "again.")
        spec = json.loads(str(data.pop("__spec__")))
        regressor = PoseRegressor(spec["image_size"], spec["pose_dim"], head=spec["head"],
                                  filters=tuple(spec["filters"]), rngs=nnx.Rngs(0))
        model = cls(regressor, data.pop("__pose_mean__"), data.pop("__pose_scale__"),
                    data.pop("__losses__"))
        fill(regressor, data, path, "run visuomotor pretrain-pose again with this version")
        return model

    def predict(self, images: np.ndarray, batch: int = 100) -> np.ndarray:
        """Predicted points (n, 3P) in metres."""
        graphdef, state = nnx.split(self.regressor)
        out = [np.asarray(_apply(graphdef)(state, jnp.asarray(images[i:i + batch])))
               for i in range(0, len(images), batch)]
        return np.concatenate(out) * self.pose_scale + self.pose_mean


def load_pretrained_vision(policy, path) -> PoseModel:
    """Copy the vision layers of a saved pose model into a visuomotor `policy` (the
    paper's initialisation of the end-to-end phase); returns the pose model."""
    model = PoseModel.load(path)
    trunk, pretrained = policy.network.trunk, model.regressor.trunk
    if (trunk.image_size, trunk.head) != (pretrained.image_size, pretrained.head):
        raise ValueError(f"{path}: vision layers for {pretrained.image_size} px images and "
                         f"head {pretrained.head!r}, the policy has {trunk.image_size} px "
                         f"and {trunk.head!r}. Fix: pretrain with the policy's image size "
                         "and head (visuomotor pretrain-pose --image-size ... --heads ...).")
    fill(trunk, flat_arrays(pretrained), path, "pretrain with the policy's filters")
    return model


@functools.cache
def _apply(graphdef):
    return jax.jit(lambda state, images: nnx.merge(graphdef, state)(images))


def train(data: PoseData, head: str = "spatial_softmax",
          settings: PoseTrainingSettings | None = None,
          filters: tuple[int, int, int] = (64, 32, 32),
          progress: Callable[[int, float], None] | None = None,
          checkpoint: Path | None = None, checkpoint_seconds: float = 600.0) -> PoseModel:
    """Fit a `PoseRegressor` with `head` to the standardised poses (mean squared error,
    Adam on mini-batches); `progress(step, loss)` after each step.

    With `checkpoint`, the training state is written there every `checkpoint_seconds`
    and a checkpoint of the same data, head and settings found there is resumed: the
    result equals an uninterrupted run's (a 240 px head takes hours). The caller removes
    the file once it has saved the model.

    One jitted step per batch, not one compiled scan as for the small policies: with
    convolutions a step takes far longer than its dispatch, and XLA's CPU scan of them
    was several times slower than the loop."""
    s = settings or PoseTrainingSettings()
    size = data.images.shape[1]
    mean, scale = data.poses.mean(axis=0), data.poses.std(axis=0) + 1e-9
    targets = np.asarray((data.poses - mean) / scale, np.float32)
    model = PoseRegressor(size, data.poses.shape[1], head=head, filters=filters,
                          rngs=nnx.Rngs(s.seed))
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    optimizer = optax.adam(s.learning_rate)
    opt_state = optimizer.init(params)

    @jax.jit
    def step(params, opt_state, images, targets):
        def loss(params):
            predicted = nnx.merge(graphdef, params, rest)(images)
            return jnp.mean((predicted - targets) ** 2)

        value, grads = jax.value_and_grad(loss)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), opt_state, value

    rng = np.random.default_rng(s.seed)
    batch = min(s.batch_size, len(data))
    losses = np.empty(s.steps)
    first, earlier_seconds = 0, 0.0
    key = _training_key(data, head, s, filters)
    if checkpoint is not None:
        saved = _load_training_state(checkpoint, key, (params, opt_state))
        if saved is not None:
            first, (params, opt_state), losses[:first], rng.bit_generator.state, \
                earlier_seconds = saved
    started = saved_at = time.monotonic()
    for i in range(first, s.steps):
        idx = rng.choice(len(data), batch, replace=False)
        params, opt_state, value = step(params, opt_state, data.images[idx], targets[idx])
        losses[i] = float(value)
        if progress is not None:
            progress(i, losses[i])
        if checkpoint is not None and time.monotonic() - saved_at >= checkpoint_seconds:
            saved_at = time.monotonic()
            _save_training_state(checkpoint, key, i + 1, (params, opt_state),
                                 losses[:i + 1], rng, earlier_seconds + saved_at - started)
    nnx.update(model, params)
    return PoseModel(model, mean, scale, losses,
                     training_seconds=earlier_seconds + time.monotonic() - started)


def _training_key(data: PoseData, head: str, settings: PoseTrainingSettings,
                  filters: tuple[int, ...]) -> str:
    """What a checkpoint must have been trained on to be resumed: a digest of the data,
    the head, the settings and the filters."""
    digest = hashlib.sha256(repr((head, settings, tuple(filters))).encode())
    digest.update(np.ascontiguousarray(data.images).data)
    digest.update(np.ascontiguousarray(data.poses).data)
    return digest.hexdigest()


def _save_training_state(path: Path, key: str, step: int, state, losses: np.ndarray,
                         rng: np.random.Generator, seconds: float) -> None:
    """Parameters and optimiser state as arrays (no pickled classes), with the step, the
    losses so far, the batch sampler's state and the training time so far, written whole
    or not at all."""
    leaves = [np.asarray(leaf) for leaf in jax.tree.leaves(state)]
    meta = {"key": key, "step": step, "rng": rng.bit_generator.state, "seconds": seconds}
    with replacing(path) as partial:
        np.savez(partial, *leaves, __losses__=losses, __meta__=np.array(json.dumps(meta)))


def _load_training_state(path: Path, key: str, like):
    """(step, state, losses, rng state, seconds) from a checkpoint of this training at `path`;
    None if there is none or it belongs to other data or settings (training starts
    over and overwrites it)."""
    if not path.exists():
        return None
    with np.load(path) as saved:
        meta = json.loads(str(saved["__meta__"]))
        if meta["key"] != key:
            return None
        leaves, treedef = jax.tree.flatten(like)
        if sum(name.startswith("arr_") for name in saved.files) != len(leaves):
            return None
        stored = [saved[f"arr_{i}"] for i in range(len(leaves))]
        if any(a.shape != np.shape(b) for a, b in zip(stored, leaves, strict=True)):
            return None
        state = jax.tree.unflatten(treedef, [jnp.asarray(a) for a in stored])
        return meta["step"], state, saved["__losses__"], meta["rng"], meta["seconds"]


def point_errors(model: PoseModel, data: PoseData) -> np.ndarray:
    """Per image, the mean over the target's points of the Euclidean error (metres)."""
    predicted = model.predict(data.images).reshape(len(data), -1, 3)
    truth = data.poses.reshape(len(data), -1, 3)
    return np.linalg.norm(predicted - truth, axis=-1).mean(axis=-1)
