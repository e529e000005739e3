"""Re-centre a cost expansion taken around a trajectory into absolute coordinates.

`visuomotor.costs` expands around a nominal trajectory (x_bar_t, u_bar_t):
    c_t(x_bar + dx, u_bar + du) ~ l + lx.dx + lu.du + 1/2 dx^T lxx dx + 1/2 du^T luu du
                                  + du^T lux dx,
while the trajectory optimiser (`visuomotor.trajopt`) takes the same quadratic written in
x and u themselves. With z = [x; u], z_bar the expansion point, g = [lx; lu] and H the
joint Hessian, the absolute form has Hessian H, gradient g - H z_bar and value
l - g.z_bar + 1/2 z_bar^T H z_bar (the authors' code does the same shift per sample).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp

if TYPE_CHECKING:
    from visuomotor.costs import CostExpansion
else:
    CostExpansion = Any


def absolute_expansion(cost: CostExpansion, x: jax.Array, u: jax.Array) -> CostExpansion:
    """The expansion `cost`, taken around x (T, dX), u (T, dU), in absolute coordinates.

    cost: l (T,), lx (T, dX), lu (T, dU), lxx (T, dX, dX), luu (T, dU, dU), lux (T, dU, dX).
    Returns an object of the same type with the same shapes (Hessians unchanged).
    """
    x, u = jnp.asarray(x), jnp.asarray(u)
    lxx, luu, lux = cost.lxx, cost.luu, cost.lux
    Hx = jnp.einsum("tij,tj->ti", lxx, x) + jnp.einsum("tui,tu->ti", lux, u)  # (H z_bar)_x
    Hu = jnp.einsum("tij,tj->ti", luu, u) + jnp.einsum("tuj,tj->tu", lux, x)  # (H z_bar)_u
    g_dot_z = jnp.einsum("ti,ti->t", cost.lx, x) + jnp.einsum("ti,ti->t", cost.lu, u)
    zHz = jnp.einsum("ti,ti->t", x, Hx) + jnp.einsum("ti,ti->t", u, Hu)
    return type(cost)(
        l=cost.l - g_dot_z + 0.5 * zHz,
        lx=cost.lx - Hx,
        lu=cost.lu - Hu,
        lxx=lxx,
        luu=luu,
        lux=lux,
    )
