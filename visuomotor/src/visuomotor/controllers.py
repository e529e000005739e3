"""Time-varying linear-Gaussian controllers p(u_t | x_t) = N(K_t x_t + k_t, cov_t).

Also here: the initial controller that holds the start state, smoothed exploration noise,
and saving/loading controllers.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from visuomotor.pytree import pytree_dataclass


@pytree_dataclass
class LinearGaussianController:
    """Shapes: K (T, dU, dX), k (T, dU), cov / chol / inv_cov (T, dU, dU).

    `chol` is the lower Cholesky factor of `cov` (u = K x + k + chol @ noise) and
    `inv_cov` its inverse (the precision, used by the KL terms and policy training).
    """

    K: jax.Array
    k: jax.Array
    cov: jax.Array
    chol: jax.Array
    inv_cov: jax.Array

    @classmethod
    def from_covariance(
        cls, K: jax.Array, k: jax.Array, cov: jax.Array
    ) -> LinearGaussianController:
        """Controller with covariance `cov` (T, dU, dU); Cholesky factor and inverse derived."""
        cov = 0.5 * (cov + jnp.swapaxes(cov, -1, -2))
        chol = jnp.linalg.cholesky(cov)
        eye = jnp.broadcast_to(jnp.eye(cov.shape[-1]), cov.shape)
        inv_cov = jax.vmap(lambda c: jax.scipy.linalg.cho_solve((c, True), eye[0]))(chol)
        return cls(K=K, k=k, cov=cov, chol=chol, inv_cov=inv_cov)

    @property
    def horizon(self) -> int:
        return self.K.shape[0]

    @property
    def action_dim(self) -> int:
        return self.K.shape[1]

    @property
    def state_dim(self) -> int:
        return self.K.shape[2]

    def act(self, t: int, x: jax.Array, noise: jax.Array) -> jax.Array:
        """u_t for state x (dX,) and standard-normal noise (dU,)."""
        return self.K[t] @ x + self.k[t] + self.chol[t] @ noise

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the controller to an `.npz` file."""
        np.savez(path, K=np.asarray(self.K), k=np.asarray(self.k), cov=np.asarray(self.cov))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> LinearGaussianController:
        with np.load(path) as data:
            return cls.from_covariance(
                jnp.asarray(data["K"]), jnp.asarray(data["k"]), jnp.asarray(data["cov"])
            )


@dataclass(frozen=True)
class InitialControllerSettings:
    """The guessed model and cost of the initial controller.

    The state is taken to start with joint positions then joint velocities of the
    `action_dim` actuated joints; torques act as accelerations scaled by `gains` (the
    inverse of PD gains, per joint). The controller is the LQR solution that holds the
    start state under that model: stiff in position, softer in velocity, with variance
    `initial_variance` (a safe first exploration).
    """

    stiffness: float = 1.0
    velocity_stiffness: float = 0.5
    initial_variance: float = 1.0
    final_weight: float = 10.0
    gains: tuple[float, ...] | None = None


def initial_controller(
    x0: jax.Array, action_dim: int, horizon: int, dt: float,
    settings: InitialControllerSettings | None = None, *,
    state_order: np.ndarray | None = None, feedforward: jax.Array | None = None,
) -> LinearGaussianController:
    """LQR controller that holds `x0` (dX,) on a double-integrator guess of the dynamics.

    Joint q_i (the first `action_dim` state entries) and its velocity (the next
    `action_dim`) follow q' = q + dt v + dt^2 g u, v' = v + dt g u; other state entries
    are left alone. Cost per step: 1/2 (x - x0)^T W (x - x0) + 1/2 |u|^2, all divided by
    `initial_variance`, with W = stiffness on positions and stiffness * velocity_stiffness
    on velocities, times `final_weight` at the last step. Returns K, k and cov = Quu^-1.

    `state_order` (dX,) permutes a state laid out otherwise into that layout (e.g. a
    passive joint between the actuated ones); `feedforward` (dU,) is added to k, e.g.
    the torque that holds x0 against gravity, which the guessed model does not know.
    """
    if state_order is not None:
        order = np.asarray(state_order)
        ctrl = initial_controller(jnp.asarray(x0)[order], action_dim, horizon, dt, settings,
                                  feedforward=feedforward)
        # u = K' x[order] + k = K x + k with K[:, :, order] = K'.
        K = jnp.zeros_like(ctrl.K).at[:, :, order].set(ctrl.K)
        return LinearGaussianController.from_covariance(K, ctrl.k, ctrl.cov)
    s = settings or InitialControllerSettings()
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    dX, dU = x0.shape[0], action_dim
    if 2 * dU > dX:
        raise ValueError(f"state of size {dX} cannot hold positions and velocities of {dU} joints")
    gains = jnp.ones(dU) if s.gains is None else jnp.asarray(s.gains, dtype=jnp.float64)
    eye = jnp.eye(dU)
    A = jnp.eye(dX)
    A = A.at[:dU, dU:2 * dU].set(dt * eye)
    B = jnp.zeros((dX, dU))
    B = B.at[:dU].set(dt**2 * jnp.diag(gains)).at[dU:2 * dU].set(dt * jnp.diag(gains))
    w = jnp.zeros(dX).at[:dU].set(s.stiffness).at[dU:2 * dU].set(
        s.stiffness * s.velocity_stiffness)
    # In deviations d = x - x0 the guessed dynamics are d' = A d + B u + c, c = A x0 - x0
    # (non-zero only when x0 has a velocity).
    c = A @ x0 - x0
    W = jnp.diag(w) / s.initial_variance
    R = eye / s.initial_variance

    def backward(carry, t):
        Vxx, vx = carry
        weight = jnp.where(t == horizon - 1, s.final_weight, 1.0)
        Qxx = weight * W + A.T @ Vxx @ A
        Quu = R + B.T @ Vxx @ B
        Qux = B.T @ Vxx @ A
        v_next = vx + Vxx @ c
        qx, qu = A.T @ v_next, B.T @ v_next
        K = -jnp.linalg.solve(Quu, Qux)
        k = -jnp.linalg.solve(Quu, qu)
        Vxx = Qxx + Qux.T @ K
        Vxx = 0.5 * (Vxx + Vxx.T)
        vx = qx + Qux.T @ k
        return (Vxx, vx), (K, k, jnp.linalg.inv(Quu))

    init = (jnp.zeros((dX, dX)), jnp.zeros(dX))
    _, (K_dev, k_dev, cov) = jax.lax.scan(backward, init, jnp.arange(horizon), reverse=True)
    # The LQR above is in deviations from x0: u = K (x - x0) + k.
    k = k_dev - jnp.einsum("tux,x->tu", K_dev, x0)
    if feedforward is not None:
        k = k + jnp.asarray(feedforward, dtype=jnp.float64)[None]
    return LinearGaussianController.from_covariance(K_dev, k, cov)


def smooth_noise(
    key: jax.Array, horizon: int, action_dim: int, sigma: float = 2.0
) -> jax.Array:
    """Exploration noise (T, dU): standard normal, smoothed along time by a Gaussian filter
    of `sigma` steps, then rescaled to unit variance per action dimension (so smoothing
    changes the noise's correlation, not its size)."""
    noise = jax.random.normal(key, (horizon, action_dim), dtype=jnp.float64)
    if sigma <= 0:
        return noise
    radius = int(4 * sigma + 0.5)
    offsets = jnp.arange(-radius, radius + 1)
    kernel = jnp.exp(-0.5 * (offsets / sigma) ** 2)
    kernel = kernel / kernel.sum()
    padded = jnp.pad(noise, ((radius, radius), (0, 0)), mode="symmetric")
    smoothed = jax.vmap(lambda col: jnp.convolve(col, kernel, mode="valid"), in_axes=1,
                        out_axes=1)(padded)
    std = jnp.std(smoothed, axis=0)
    return smoothed / jnp.where(std > 0, std, 1.0)
