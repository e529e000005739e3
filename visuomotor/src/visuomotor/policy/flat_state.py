"""A Flax NNX module's state as flat {"network/layers/0/kernel": array} mappings, the
form `.npz` files hold (policies and pose models are saved this way: a few arrays, no
checkpointing library needed)."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np
from flax import nnx


def flat_arrays(module: nnx.Module) -> dict[str, np.ndarray]:
    """The module's whole state, keyed by "/"-joined paths."""
    flat = nnx.traversals.flatten_mapping(nnx.to_pure_dict(nnx.state(module)))
    return {"/".join(map(str, path)): np.asarray(value) for path, value in flat.items()}


def fill(module: nnx.Module, arrays: dict[str, Any], source: Any, fix: str) -> None:
    """Set the module's state from `flat_arrays` output of the same architecture; a
    mismatch of keys or shapes is an error naming `source` and ending with `fix`."""
    expected = flat_arrays(module)
    if set(expected) != set(arrays):
        raise ValueError(f"{source}: holds {sorted(set(arrays) ^ set(expected))[:4]} that "
                         f"this architecture does not (or lacks them). Fix: {fix}")
    for key, value in arrays.items():
        if expected[key].shape != np.shape(value):
            raise ValueError(f"{source}: {key} has shape {np.shape(value)}, this "
                             f"architecture {expected[key].shape}. Fix: {fix}")
    # List indices in the paths ("layers/0/kernel") back to ints.
    pure = nnx.traversals.unflatten_mapping({
        tuple(int(k) if k.isdigit() else k for k in key.split("/")): jnp.asarray(value)
        for key, value in arrays.items()})
    state = nnx.state(module)
    nnx.replace_by_pure_dict(state, pure)
    nnx.update(module, state)
