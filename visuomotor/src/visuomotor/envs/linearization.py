"""The true model's linearisation: MuJoCo's control-step map around a trajectory.

The control-step map is x_{t+1} = g(x_t, u_t): u_t is clipped to the actuator range and
held for `task.substeps` physics steps. Around (x_t, u_t) the state is set with
`MujocoAgent.set_state`; before every physics substep `mujoco.mjd_transitionFD`
(centred differences) gives A_s = d s_{k+1}/d s_k and B_s = d s_{k+1}/d u with
s = [qpos, qvel] (hinge joints only, so the tangent space of qpos is qpos itself), then
the substep is taken. The chain rule over the substeps, with u held constant, gives

    A = A_{S-1} ... A_0,    B = sum_k A_{S-1} ... A_{k+1} B_k.

MuJoCo's difference on a control that sits on its limit is one-sided (into the range);
a control strictly outside its range gets a zero column (the derivative of the clip).
Tasks with end-effector points in the state (arm7_peg: x = [qpos, qvel, ee]) get the
ee rows from the site Jacobians at the next state, d ee_{t+1}/d x_t = J_{t+1} [A B]
(`Observation.ee_jac`, which holds d ee/d[qpos, qvel] incl. the mj_jacDot term of the
point velocities), and zero columns for the ee block of x_t (it is a function of
qpos/qvel, not an independent input of g). f_t = g(x_t, u_t) - F_t [x_t; u_t], so the
model reproduces the nominal next state exactly; cov = `model_noise` * I.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from visuomotor.dynamics import LinearDynamics
from visuomotor.envs import Task, make_agent
from visuomotor.envs.mujoco_agent import mujoco  # after its MUJOCO_GL=egl default

MODEL_NOISE = 1e-8  # covariance of the returned linear dynamics (deterministic simulator)


def _substep_linearisation(agent, u: np.ndarray, eps: float):
    """From the agent's current state, take one control step with action u (clipped),
    returning (A, B) of s = [qpos, qvel] over the step and the observation after it."""
    m, d, task = agent.model, agent.data, agent.task
    nv, nu = m.nv, m.nu
    n = 2 * nv + m.na
    uc = np.clip(u, agent.u_min, agent.u_max)
    d.ctrl[:] = uc
    A_tot = np.eye(n)
    B_tot = np.zeros((n, nu))
    A = np.zeros((n, n))
    B = np.zeros((n, nu))
    with agent.physics():
        for _ in range(task.substeps):
            mujoco.mjd_transitionFD(m, d, eps, True, A, B, None, None)
            A_tot = A @ A_tot
            B_tot = A @ B_tot + B
            mujoco.mj_step(m, d, 1)
    inside = (u >= agent.u_min) & (u <= agent.u_max)
    B_tot = B_tot * inside[None, :]
    obs = agent.set_state(d.qpos.copy(), d.qvel.copy())  # mj_forward + observe, as step()
    return A_tot[: 2 * nv], B_tot[: 2 * nv], obs


def linearise_step(agent, x: np.ndarray, u: np.ndarray, eps: float = 1e-6):
    """Linearisation of one control step of `agent` (a MujocoAgent, already in the wanted
    condition's scene) around state x (dX,) and action u (dU,).

    Returns F (dX, dX+dU), f (dX,) with F [x; u] + f = g(x, u), and the next observation.
    """
    task = agent.task
    nq, dX, dU = task.nq, task.dX, task.dU
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    agent.set_state(x[:nq], x[nq : 2 * nq])
    A, B, obs = _substep_linearisation(agent, u, eps)
    F = np.zeros((dX, dX + dU))
    F[: 2 * nq, : 2 * nq] = A
    F[: 2 * nq, dX:] = B
    if task.ee_in_state:
        J = np.asarray(obs.ee_jac)[:, : 2 * nq]  # d ee / d [qpos, qvel] at the next state
        F[2 * nq :] = J @ F[: 2 * nq]
    f = obs.x - F @ np.concatenate([x, u])
    return F, f, obs


def true_dynamics(
    task: Task,
    condition: int,
    x,
    u,
    *,
    agent=None,
    eps: float = 1e-6,
    model_noise: float = MODEL_NOISE,
) -> LinearDynamics:
    """Linearisation of the true control-step map around x (T, dX), u (T, dU).

    F_t = d g / d [x_t; u_t] (chain rule of `mjd_transitionFD` over the substeps, see the
    module docstring), f_t = g(x_t, u_t) - F_t [x_t; u_t], cov_t = model_noise * I.
    All T steps are linearised (the last is unused by the LQR but cheap).
    """
    agent = make_agent(task) if agent is None else agent
    x = np.asarray(x, dtype=np.float64)
    u = np.asarray(u, dtype=np.float64)
    T, dX = x.shape
    dU = u.shape[1]
    nq = task.nq
    agent.set_state(x[0, :nq], x[0, nq : 2 * nq], condition=condition)
    F = np.empty((T, dX, dX + dU))
    f = np.empty((T, dX))
    for t in range(T):
        F[t], f[t], _ = linearise_step(agent, x[t], u[t], eps)
    cov = np.broadcast_to(model_noise * np.eye(dX), (T, dX, dX))
    return LinearDynamics(F=jnp.asarray(F), f=jnp.asarray(f), cov=jnp.asarray(cov))
