"""`steps` iterations of Optax's L-BFGS (with its zoom line search) as one compiled loop:
PILCO's GP hyperparameters and its controller are both fitted this way.

`loss` must be a module-level function and the data its extra arguments, so that each
(loss, shapes) compiles once however often it is called (a closure over the data would
compile again on every call: minutes per PILCO iteration)."""

from __future__ import annotations

from functools import partial

import jax
import optax


@partial(jax.jit, static_argnums=(0, 2))
def lbfgs(loss, params, steps: int, *args):
    """(params after `steps` L-BFGS steps on loss(params, *args), the loss there)."""
    def objective(p):
        return loss(p, *args)

    solver = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(objective)

    def step(carry, _):
        p, state = carry
        value, grad = value_and_grad(p, state=state)
        updates, state = solver.update(grad, state, p, value=value, grad=grad,
                                       value_fn=objective)
        return (optax.apply_updates(p, updates), state), value

    (p, _), _ = jax.lax.scan(step, (params, solver.init(params)), None, length=steps)
    return p, objective(p)
