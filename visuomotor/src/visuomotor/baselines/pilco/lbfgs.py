"""`steps` iterations of Optax's L-BFGS (with its zoom line search) as one compiled loop:
PILCO's GP hyperparameters and its controller are both fitted this way."""

from __future__ import annotations

import jax
import optax


def lbfgs(loss, params, steps: int):
    """(params after `steps` L-BFGS steps on loss(params), the loss there)."""
    solver = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(loss)

    @jax.jit
    def run(params):
        def step(carry, _):
            p, state = carry
            value, grad = value_and_grad(p, state=state)
            updates, state = solver.update(grad, state, p, value=value, grad=grad,
                                           value_fn=loss)
            return (optax.apply_updates(p, updates), state), value

        (p, _), _ = jax.lax.scan(step, (params, solver.init(params)), None, length=steps)
        return p, loss(p)

    return run(params)
