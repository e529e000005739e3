"""The networks of the paper's simulated experiments, in Flax NNX (float32).

- `MLP((), ...)`: a linear policy (no hidden layer), the closed-form case of the tests;
- `MLP((h,), activation="softplus")`: one soft-rectifier layer, log(1 + exp(z)), the
  full-state policies of the simulated comparisons (a few hundred parameters);
- `MLP((40, 40))`: two ReLU layers of 40, the full-state network of trajectory pretraining.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
from flax import nnx

ACTIVATIONS = {"relu": jax.nn.relu, "softplus": jax.nn.softplus, "tanh": jnp.tanh}


class MLP(nnx.Module):
    """Fully connected layers with `activation` between them and a linear output."""

    def __init__(self, in_dim: int, out_dim: int, hidden: Sequence[int] = (40, 40), *,
                 activation: str = "relu", rngs: nnx.Rngs) -> None:
        if activation not in ACTIVATIONS:
            raise ValueError(f"activation {activation!r}: choose one of "
                             f"{', '.join(ACTIVATIONS)}")
        sizes = [in_dim, *hidden, out_dim]
        self.layers = nnx.List([
            nnx.Linear(a, b, param_dtype=jnp.float32, dtype=jnp.float32, rngs=rngs)
            for a, b in itertools.pairwise(sizes)])
        self.activation = activation

    def __call__(self, x: jax.Array) -> jax.Array:
        act = ACTIVATIONS[self.activation]
        x = x.astype(jnp.float32)
        for layer in self.layers[:-1]:
            x = act(layer(x))
        return self.layers[-1](x)
