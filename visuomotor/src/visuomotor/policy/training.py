"""Supervised training of the policy's mean on the controllers' actions.

The loss of guided policy search's policy step: for each training pair (observation o,
controller mean u*, controller precision W), 1/2 (mu(o) - u*)^T W (mu(o) - u*), averaged
over pairs, so that the network follows the controllers most closely where they are
most certain. Adam (Optax) on mini-batches, with L2 weight decay.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx

from visuomotor.policy.gaussian import GaussianPolicy


@dataclass(frozen=True)
class TrainingSettings:
    """The authors' defaults: 3000-5000 Adam steps per iteration, learning rate 1e-3,
    batches of 25, weight decay 0.005. `batch_size=None` trains on all pairs at once."""

    steps: int = 3000
    batch_size: int | None = 25
    learning_rate: float = 1e-3
    weight_decay: float = 0.005
    seed: int = 0


def weighted_loss(policy: GaussianPolicy, observations: jax.Array, target_mean: jax.Array,
                  target_precision: jax.Array) -> jax.Array:
    """Mean over pairs of 1/2 (mu(o) - u*)^T W (mu(o) - u*); shapes (M, dO), (M, dU),
    (M, dU, dU)."""
    d = policy.mean(observations) - target_mean.astype(jnp.float32)
    return 0.5 * jnp.mean(jnp.einsum("mi,mij,mj->m", d, target_precision.astype(jnp.float32),
                                     d))


def dataset_loss(policy: GaussianPolicy, observations: jax.Array, target_mean: jax.Array,
                 target_precision: jax.Array, batch: int = 500) -> float:
    """`weighted_loss` over all pairs, compiled and `batch` pairs at a time: an eager
    call on a visuomotor batch of 4,500 images peaked at 20 GB and took 42 s."""
    graphdef, state = nnx.split(policy)
    loss = _compiled_loss(graphdef)
    m = observations.shape[0]
    total = sum(float(loss(state, observations[i:i + batch], target_mean[i:i + batch],
                           target_precision[i:i + batch])) * min(batch, m - i)
                for i in range(0, m, batch))
    return total / m


@functools.cache
def _compiled_loss(graphdef: nnx.GraphDef):
    return jax.jit(lambda state, *pairs: weighted_loss(nnx.merge(graphdef, state), *pairs))


def _optimizer(settings: TrainingSettings) -> optax.GradientTransformation:
    # L2 decay added to the gradient before Adam: the same as 1/2 wd |w|^2 in the loss.
    return optax.chain(optax.add_decayed_weights(settings.weight_decay),
                       optax.adam(settings.learning_rate))


@functools.cache
def _trainer(graphdef: nnx.GraphDef, settings: TrainingSettings, scan: bool = True):
    """A fit's steps, compiled once per architecture and settings: as one `lax.scan`
    for the small full-state networks (a Python loop of jitted steps spends more time
    dispatching than computing on them), or one jitted step per batch for the
    visuomotor CNN (`scan=False`: XLA's CPU scan of its steps ran 10x slower than the
    same steps in a loop, 13.4 vs 1.4 s for a policy step on arm7_cube at 32 px)."""
    optimizer = _optimizer(settings)

    def loss(params, rest, obs, mean, precision):
        return weighted_loss(nnx.merge(graphdef, params, rest), obs, mean, precision)

    def step(carry, idx, obs, mean, precision, rest):
        params, opt_state = carry
        value, grads = jax.value_and_grad(loss)(params, rest, obs[idx], mean[idx],
                                                precision[idx])
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), value

    @jax.jit
    def train_scan(params, rest, obs, mean, precision, batches):
        (params, _), losses = jax.lax.scan(
            lambda carry, idx: step(carry, idx, obs, mean, precision, rest),
            (params, optimizer.init(params)), batches)
        return params, losses

    jitted_step = jax.jit(step)

    def train_loop(params, rest, obs, mean, precision, batches):
        carry, losses = (params, optimizer.init(params)), []
        for idx in batches:
            carry, value = jitted_step(carry, idx, obs, mean, precision, rest)
            losses.append(value)
        return carry[0], jnp.stack(losses)

    return train_scan if scan else train_loop


def fit(policy: GaussianPolicy, observations: jax.Array, target_mean: jax.Array,
        target_precision: jax.Array, settings: TrainingSettings | None = None, *,
        trainable: nnx.filterlib.Filter = nnx.Param) -> np.ndarray:
    """Train `policy.mean` on the pairs (M, ...) in place; returns the loss of each step.

    The first call also fixes the policy's input normalisation from these observations.
    Each call starts Adam afresh, as the authors' code does at every iteration. Only the
    parameters `trainable` selects change (e.g. the fully connected layers alone).
    """
    s = settings or TrainingSettings()
    obs = jnp.asarray(observations, jnp.float32)
    mean = jnp.asarray(target_mean, jnp.float32)
    precision = jnp.asarray(target_precision, jnp.float32)
    m = obs.shape[0]
    if not (mean.shape[0] == precision.shape[0] == m):
        raise ValueError(f"{m} observations, {mean.shape[0]} target means and "
                         f"{precision.shape[0]} precisions: need one of each per pair")
    if not bool(policy.normalized.get_value()):
        policy.set_normalization(obs)
    batch = m if s.batch_size is None else min(s.batch_size, m)
    rng = np.random.default_rng(s.seed)
    batches = (np.broadcast_to(np.arange(m), (s.steps, m)) if batch == m else
               np.stack([rng.choice(m, size=batch, replace=False) for _ in range(s.steps)]))
    graphdef, params, rest = nnx.split(policy, trainable, ...)
    if not jax.tree.leaves(params):
        raise ValueError(f"no parameters of the policy match trainable={trainable!r}")
    trainer = _trainer(graphdef, s, scan=not policy.has_convolutions)
    params, losses = trainer(params, rest, obs, mean, precision, jnp.asarray(batches))
    nnx.update(policy, params)
    return np.asarray(losses)
