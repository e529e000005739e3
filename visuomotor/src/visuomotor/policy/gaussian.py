"""The Gaussian policy of guided policy search: pi(u | o) = N(mu(o), Sigma).

`mu` is any Flax NNX network applied to normalised observations; Sigma does not depend
on the observation. In BADMM GPS it has a closed form, the inverse of the controllers'
mean precision (`covariance_from_precisions`), so only `mu` is trained.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import nnx

from visuomotor.policy.flat_state import fill, flat_arrays
from visuomotor.policy.networks import MLP


class Statistic(nnx.Variable):
    """State of the policy that training does not touch (normalisation, covariance)."""


class GaussianPolicy(nnx.Module):
    """N(network((o - obs_mean) / obs_scale), cov) over actions of size `action_dim`."""

    def __init__(self, network: nnx.Module, obs_dim: int, action_dim: int, *,
                 spec: dict[str, Any] | None = None,
                 standardized_dims: int | None = None) -> None:
        self.network = network
        #: Only the first `standardized_dims` inputs are standardised (all if None): a
        #: visuomotor observation's pixels go to the network as they are.
        self.standardized_dims = obs_dim if standardized_dims is None else standardized_dims
        self.obs_mean = Statistic(jnp.zeros(obs_dim, jnp.float32))
        self.obs_scale = Statistic(jnp.ones(obs_dim, jnp.float32))
        self.normalized = Statistic(jnp.array(False))
        self.cov = Statistic(jnp.eye(action_dim, dtype=jnp.float64))
        #: How to build the network again (`load`), as JSON (a static attribute must be
        #: hashable); "null" for networks built elsewhere.
        self.spec = json.dumps(spec)

    @classmethod
    def mlp(cls, obs_dim: int, action_dim: int, hidden: tuple[int, ...] = (40, 40), *,
            activation: str = "relu", seed: int = 0) -> GaussianPolicy:
        """A policy around `MLP(obs_dim, action_dim, hidden, activation)`."""
        spec = {"kind": "mlp", "obs_dim": obs_dim, "action_dim": action_dim,
                "hidden": list(hidden), "activation": activation, "seed": seed}
        network = MLP(obs_dim, action_dim, hidden, activation=activation,
                      rngs=nnx.Rngs(seed))
        return cls(network, obs_dim, action_dim, spec=spec)

    @classmethod
    def visuomotor(cls, image_size: int, config_dim: int, action_dim: int, *,
                   head: str = "spatial_softmax", hidden: tuple[int, ...] = (40, 40),
                   seed: int = 0) -> GaussianPolicy:
        """A policy around `VisuomotorNetwork`: observations [configuration (dC); RGB
        image (image_size^2 * 3)]; only the configuration is standardised."""
        from visuomotor.policy.vision import VisuomotorNetwork

        spec = {"kind": "visuomotor", "image_size": image_size, "config_dim": config_dim,
                "action_dim": action_dim, "head": head, "hidden": list(hidden), "seed": seed}
        network = VisuomotorNetwork(image_size, config_dim, action_dim, head=head,
                                    hidden=hidden, rngs=nnx.Rngs(seed))
        return cls(network, config_dim + image_size * image_size * 3, action_dim,
                   spec=spec, standardized_dims=config_dim)

    @property
    def has_convolutions(self) -> bool:
        """A visuomotor network (`visuomotor`), trained step by step (training.py)."""
        spec = json.loads(self.spec)
        return bool(spec) and spec.get("kind") == "visuomotor"

    @property
    def obs_dim(self) -> int:
        return self.obs_mean.get_value().shape[0]

    @property
    def action_dim(self) -> int:
        return self.cov.get_value().shape[0]

    def set_normalization(self, observations: jax.Array) -> None:
        """Normalise inputs by the mean and standard deviation of `observations` (M, dO)
        (done once, on the first training data, so that the network's inputs keep their
        meaning from one iteration to the next); constant inputs are only centred, and
        inputs past `standardized_dims` left alone."""
        n = self.standardized_dims
        obs = jnp.asarray(observations, jnp.float64).reshape(-1, self.obs_dim)[:, :n]
        std = jnp.std(obs, axis=0)
        rest = self.obs_dim - n
        mean = jnp.concatenate([jnp.mean(obs, axis=0), jnp.zeros(rest)])
        scale = jnp.concatenate([jnp.where(std > 1e-8, std, 1.0), jnp.ones(rest)])
        self.obs_mean.set_value(mean.astype(jnp.float32))
        self.obs_scale.set_value(scale.astype(jnp.float32))
        self.normalized.set_value(jnp.array(True))

    def mean(self, observations: jax.Array) -> jax.Array:
        """mu(o) for observations (..., dO)."""
        obs = jnp.asarray(observations, jnp.float32)
        x = (obs - self.obs_mean.get_value()) / self.obs_scale.get_value()
        return self.network(x)

    @property
    def chol(self) -> jax.Array:
        return jnp.linalg.cholesky(self.cov.get_value())

    @property
    def precision(self) -> jax.Array:
        return jnp.linalg.inv(self.cov.get_value())

    def act(self, observation: jax.Array, noise: jax.Array) -> jax.Array:
        """An action for one observation (dO,) and standard-normal noise (dU,)."""
        return self.mean(observation).astype(jnp.float64) + self.chol @ noise

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the policy's state (and, for MLPs, how to rebuild it) to an `.npz` file."""
        np.savez(path, **flat_arrays(self), __spec__=np.array(self.spec))

    def load_state(self, path: str | os.PathLike[str]) -> None:
        """Fill this policy (of the same architecture) from a file written by `save`."""
        with np.load(path) as data:
            flat = {key: data[key] for key in data.files if key != "__spec__"}
        fill(self, flat, path, "load it into a policy built with the same network.")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GaussianPolicy:
        """A policy saved by `save`, its network (MLP or visuomotor) rebuilt from the file."""
        with np.load(path) as data:
            spec = json.loads(str(data["__spec__"]))
        kind = spec.get("kind") if spec else None
        if kind == "mlp":
            policy = cls.mlp(spec["obs_dim"], spec["action_dim"], tuple(spec["hidden"]),
                             activation=spec["activation"], seed=spec["seed"])
        elif kind == "visuomotor":
            policy = cls.visuomotor(spec["image_size"], spec["config_dim"],
                                    spec["action_dim"], head=spec["head"],
                                    hidden=tuple(spec["hidden"]), seed=spec["seed"])
        else:
            raise ValueError(f"{Path(path)}: the network was not built by "
                             "GaussianPolicy.mlp or .visuomotor. Fix: build the policy "
                             "yourself and call load_state(path).")
        policy.load_state(path)
        return policy


def covariance_from_precisions(precisions: jax.Array) -> jax.Array:
    """The policy covariance minimising the KL terms in closed form: the inverse of the
    controllers' precisions averaged over samples and steps (..., dU, dU)."""
    prec = jnp.asarray(precisions, jnp.float64)
    mean = jnp.mean(prec.reshape(-1, *prec.shape[-2:]), axis=0)
    cov = jnp.linalg.inv(0.5 * (mean + mean.T))
    return 0.5 * (cov + cov.T)
