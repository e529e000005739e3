"""Resistive-force drag: slender links in a viscous fluid, pushed back in proportion to
their velocity, harder across a link than along it.

This is the fluid of the classic swimmer (Coulom 2002; resistive force theory). MuJoCo's
own fluid models do not give it: their drag from the medium's density is quadratic in
velocity (zero slope at rest, so linear models fitted around a still body see no
thrust) and their viscous drag is the same in every direction (so it gives no thrust at
all). Written here because no library adds it; it runs inside MuJoCo's passive-force
callback, so every physics step sees it, finite differences (`mjd_transitionFD`, iLQG's
linearisation) included.

For each link (a body whose geometry is a straight segment of `length` metres along its
own x axis, centred on its centre of mass), with t the link's axis, v its centre's
velocity and w its angular velocity, the drag is integrated along the link:

    F = -length (tangent (v.t) t + normal (v - (v.t) t))
    torque = -normal length^3 / 12 (w - (w.t) t)

MuJoCo has one passive-force callback per process, and while a Python callback is
installed no model can be compiled (MuJoCo calls it on models Python has not wrapped
yet). So the callback is installed only around physics calls: `attach` registers a
model's drag, and `acting(model)` is the context in which to step it (MujocoAgent and
iLQG's linearisation do); other models stepped meanwhile feel nothing.
"""

from __future__ import annotations

import contextlib
import weakref
from collections.abc import Iterator
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class ResistiveDrag:
    """Drag coefficients (N s/m per metre of link) and the links they act on."""

    bodies: tuple[str, ...]
    normal: float
    tangent: float
    length: float = 1.0

    def __post_init__(self):
        if not self.bodies:
            raise ValueError("ResistiveDrag needs at least one body")
        if min(self.normal, self.tangent) < 0 or self.length <= 0:
            raise ValueError(f"drag coefficients must be >= 0 and the length > 0, not "
                             f"normal {self.normal}, tangent {self.tangent}, length "
                             f"{self.length}")


class _AttachedDrag:
    """A ResistiveDrag bound to one compiled model (its body ids, its buffers)."""

    def __init__(self, model: mujoco.MjModel, drag: ResistiveDrag):
        ids = []
        for name in drag.bodies:
            i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            if i < 0:
                raise ValueError(f"resistive drag: the model has no body named {name!r}")
            ids.append(i)
        self.ids = ids
        self.drag = drag
        self._velocity = np.zeros(6)
        self._force = np.zeros(3)
        self._torque = np.zeros(3)

    def apply(self, m: mujoco.MjModel, d: mujoco.MjData) -> None:
        # Called at every physics step, so in plain floats: numpy's per-call overhead on
        # 3-vectors (np.cross alone) costs more than MuJoCo's whole step.
        drag, velocity, force, torque = self.drag, self._velocity, self._force, self._torque
        length, normal, tangent = drag.length, drag.normal, drag.tangent
        along, across = -length * tangent, -length * normal
        turning = normal * length**3 / 12.0
        for body in self.ids:
            # [angular; linear] velocity at the centre of mass, in world axes
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
            wx, wy, wz, vx, vy, vz = velocity.tolist()
            tx, _, _, ty, _, _, tz, _, _ = d.xmat[body].tolist()  # the link's x axis
            v_t = vx * tx + vy * ty + vz * tz
            w_t = wx * tx + wy * ty + wz * tz
            force[:] = (along * v_t * tx + across * (vx - v_t * tx),
                        along * v_t * ty + across * (vy - v_t * ty),
                        along * v_t * tz + across * (vz - v_t * tz))
            torque[:] = (-turning * (wx - w_t * tx), -turning * (wy - w_t * ty),
                         -turning * (wz - w_t * tz))
            mujoco.mj_applyFT(m, d, force, torque, d.xipos[body], body, d.qfrc_passive)


# id(model) -> its drag. Entries leave when their model is garbage-collected.
_ATTACHED: dict[int, _AttachedDrag] = {}


def _passive(m: mujoco.MjModel, d: mujoco.MjData) -> None:
    attached = _ATTACHED.get(id(m))
    if attached is not None:
        attached.apply(m, d)


def attach(model: mujoco.MjModel, drag: ResistiveDrag) -> None:
    """Register `drag` on `model`: its physics steps inside `acting(model)` feel it, on
    top of the model's own passive forces."""
    _ATTACHED[id(model)] = _AttachedDrag(model, drag)
    weakref.finalize(model, _ATTACHED.pop, id(model), None)


def has_drag(model: mujoco.MjModel) -> bool:
    """Whether `drag` has been attached to `model`."""
    return id(model) in _ATTACHED


@contextlib.contextmanager
def acting(model: mujoco.MjModel) -> Iterator[None]:
    """Within this context physics calls on `model` feel its drag (if it has one)."""
    if id(model) not in _ATTACHED:
        yield
        return
    previous = mujoco.get_mjcb_passive()
    if previous is not None and previous is not _passive:
        raise RuntimeError("resistive drag: another MuJoCo passive-force callback is "
                           "installed in this process; MuJoCo allows one")
    mujoco.set_mjcb_passive(_passive)
    try:
        yield
    finally:
        mujoco.set_mjcb_passive(previous)
