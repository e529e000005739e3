"""Task definitions: model, horizon, conditions, cost parameters and success test.

Units are metres, seconds, newton-metres. A `Task` is a frozen description; `make_agent`
builds the MuJoCo agent that simulates it. Conditions place the hole (peg tasks) or
offset the arm base (arm7_peg); each one also fixes the initial joint configuration.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from visuomotor.envs.agent import Observation
    from visuomotor.envs.mujoco_agent import MujocoAgent

ASSETS = Path(__file__).resolve().parent / "assets"


def _vec(v) -> tuple[float, ...]:
    return tuple(float(a) for a in np.asarray(v, dtype=np.float64).ravel())


@dataclass(frozen=True)
class Condition:
    """One initial condition.

    hole_pos: world position of the centre of the hole bottom (the "hole" body origin).
    base_offset: added to the arm base body's position in the model.
    init_qpos / init_qvel: initial joint angles / velocities (init_qvel None = zeros).
    """

    hole_pos: tuple[float, float, float]
    init_qpos: tuple[float, ...]
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    init_qvel: tuple[float, ...] | None = None

    def __post_init__(self):
        object.__setattr__(self, "hole_pos", _vec(self.hole_pos))
        object.__setattr__(self, "base_offset", _vec(self.base_offset))
        object.__setattr__(self, "init_qpos", _vec(self.init_qpos))
        if self.init_qvel is not None:
            object.__setattr__(self, "init_qvel", _vec(self.init_qvel))


@dataclass(frozen=True)
class CostParams:
    """c(x, u) = 1/2 wu |u|^2 + wp l12(d), d = ee_weights * (ee - target):
    l12(d) = l2/2 |d|^2 + l1 sqrt(alpha + |d|^2)  (penalty "l12").

    ee_weights has one entry per ee dimension: 1 on points, 0 on point velocities.
    """

    wu: float = 1e-6
    wp: float = 1.0
    alpha: float = 1e-5
    l1: float = 1.0
    l2: float = 1.0
    penalty: str = "l12"
    ee_weights: tuple[float, ...] = ()


@dataclass(frozen=True)
class Task:
    name: str
    model_file: str  # file name under assets/
    horizon: int  # T, control steps per episode
    dt: float  # seconds per control step
    substeps: int  # physics steps per control step (timestep = dt / substeps)
    nq: int  # joints (all hinges): qpos and qvel are nq-dimensional
    nu: int  # actuators = dU
    conditions: tuple[Condition, ...]
    test_conditions: tuple[Condition, ...] = ()
    ee_sites: tuple[str, ...] = ("peg_tip", "peg_base")  # ee_sites[0] is the peg tip
    ee_velocities: bool = False  # append the points' velocities to ee
    ee_in_state: bool = False  # append ee to x
    gravity_compensation: bool = True  # cancel gravity on gravcomp_bodies
    gravcomp_bodies: tuple[str, ...] = ()
    hole_body: str = "hole"
    base_body: str = "base"
    peg_length: float = 0.5
    hole_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # out of the hole, unit
    success_threshold: float = 0.1  # tip-to-hole-bottom distance for success
    cost: CostParams = field(default_factory=CostParams)
    camera: str = "view"
    description: str = ""

    # -- sizes ---------------------------------------------------------------------
    @property
    def T(self) -> int:
        return self.horizon

    @property
    def num_points(self) -> int:
        return len(self.ee_sites)

    @property
    def dE(self) -> int:
        return 3 * self.num_points * (2 if self.ee_velocities else 1)

    @property
    def dX(self) -> int:
        return 2 * self.nq + (self.dE if self.ee_in_state else 0)

    @property
    def dU(self) -> int:
        return self.nu

    @property
    def num_conditions(self) -> int:
        return len(self.conditions)

    @property
    def model_path(self) -> Path:
        return ASSETS / self.model_file

    # -- derived quantities ----------------------------------------------------------
    def _condition(self, condition: int | Condition) -> Condition:
        return condition if isinstance(condition, Condition) else self.conditions[condition]

    def hole_bottom(self, condition: int | Condition) -> np.ndarray:
        return np.asarray(self._condition(condition).hole_pos, dtype=np.float64)

    def target(self, condition: int | Condition) -> np.ndarray:
        """Target ee vector (dE,): tip at the hole bottom, base peg_length up the hole axis,
        further points (if any) spread evenly between them; velocities zero."""
        bottom = self.hole_bottom(condition)
        axis = np.asarray(self.hole_axis, dtype=np.float64)
        P = self.num_points
        fractions = np.linspace(0.0, 1.0, P) if P > 1 else np.zeros(1)
        points = bottom[None, :] + self.peg_length * fractions[:, None] * axis[None, :]
        parts = [points.ravel()]
        if self.ee_velocities:
            parts.append(np.zeros(3 * P))
        return np.concatenate(parts)

    def targets(self) -> np.ndarray:
        """(num_conditions, dE)."""
        return np.stack([self.target(i) for i in range(self.num_conditions)])

    def ee_weights(self) -> np.ndarray:
        if self.cost.ee_weights:
            w = np.asarray(self.cost.ee_weights, dtype=np.float64)
            if w.shape != (self.dE,):
                raise ValueError(f"cost.ee_weights has shape {w.shape}, want ({self.dE},)")
            return w
        w = np.ones(self.dE)
        if self.ee_velocities:
            w[3 * self.num_points :] = 0.0
        return w

    def step_cost(self, ee: np.ndarray, u: np.ndarray, condition: int | Condition) -> float:
        """Reference (numpy) evaluation of the per-step cost c(x_t, u_t)."""
        c = self.cost
        if c.penalty != "l12":
            raise ValueError(f"unknown penalty {c.penalty!r}")
        d = self.ee_weights() * (np.asarray(ee) - self.target(condition))
        d2 = float(d @ d)
        u = np.asarray(u, dtype=np.float64)
        return 0.5 * c.wu * float(u @ u) + c.wp * (0.5 * c.l2 * d2 + c.l1 * np.sqrt(c.alpha + d2))

    def distance(self, obs: Observation, condition: int | Condition | None = None) -> float:
        """Distance from the peg tip (first ee point) to the hole bottom of the condition
        (default: the observation's own condition index)."""
        cond = obs.condition if condition is None else condition
        return float(np.linalg.norm(np.asarray(obs.ee[:3]) - self.hole_bottom(cond)))

    def success(self, obs: Observation, condition: int | Condition | None = None) -> bool:
        return self.distance(obs, condition) < self.success_threshold

    # -- variants --------------------------------------------------------------------
    def replace(self, **changes) -> Task:
        return dataclasses.replace(self, **changes)

    def short(self, horizon: int = 20) -> Task:
        return dataclasses.replace(self, horizon=min(self.horizon, int(horizon)))

    def test_split(self) -> Task:
        """The same task on its held-out conditions."""
        if not self.test_conditions:
            raise ValueError(f"task {self.name!r} has no test conditions")
        return dataclasses.replace(self, conditions=self.test_conditions)

    def make_agent(self, **kwargs) -> MujocoAgent:
        from visuomotor.envs.mujoco_agent import MujocoAgent

        return MujocoAgent(self, **kwargs)


# -- the tasks --------------------------------------------------------------------------


def _ring(center, radius: float, n: int = 4, plane: str = "xy", phase: float = np.pi / 4):
    """n points on a circle of `radius` around `center`, in the given coordinate plane."""
    center = np.asarray(center, dtype=np.float64)
    i, j = {"xy": (0, 1), "xz": (0, 2)}[plane]
    out = []
    for k in range(n):
        a = phase + 2 * np.pi * k / n
        p = center.copy()
        p[i] += radius * np.cos(a)
        p[j] += radius * np.sin(a)
        out.append(p)
    return out


def _disk_grid(center, radius: float, plane: str):
    """Held-out positions: the centre, 4 points at radius/2 and 4 at radius (axis-aligned)."""
    pts = [np.asarray(center, dtype=np.float64)]
    pts += _ring(center, 0.5 * radius, 4, plane, phase=0.0)
    pts += _ring(center, radius, 4, plane, phase=0.0)
    return pts


# peg2d: planar; state [shoulder, elbow, wrist (passive), their velocities].
PEG2D_HOLE_CENTER = (0.6, 0.0, -1.0)
PEG2D_REGION_RADIUS = 0.2
# The peg starts hanging straight down over the centre of the hole region, its tip 0.3
# above the table top of the highest hole, so every hole is within the region radius of the start
# (starting off to one side, every condition began with a long lateral swing of the
# passive peg, and the holes on the far side were found in some seeds only).
PEG2D_INIT_QPOS = (-1.3374, 2.0314, -0.6939)  # tip (0.6, -0.3), base (0.6, 0.2)

# peg3d: 6 DoF; hole region in the table plane.
PEG3D_HOLE_CENTER = (0.5, 0.0, -0.7)
PEG3D_REGION_RADIUS = 0.1
# As in peg2d: the peg vertical, its tip 0.3 above the table top over the centre of the
# hole region, the wrist 0.7 rad inside its flex limit (from a tilted start the wrist
# reached its limit before the peg was upright and the peg stalled on the table top).
PEG3D_INIT_QPOS = (0.0, -1.3137, 0.0, 1.406, 1.4785, 0.0)  # tip (0.5, 0, -0.15)

# arm7_peg: fixed hole, the arm base moves.
ARM7_HOLE_POS = (0.6, 0.0, -0.7)
ARM7_BASE_OFFSETS = ((0.0, 0.2, 0.0), (0.0, 0.1, 0.0), (0.0, -0.1, 0.0), (0.0, -0.2, 0.0))
ARM7_TEST_BASE_OFFSETS = (
    (0.0, 0.15, 0.0),
    (0.0, 0.05, 0.0),
    (0.0, 0.0, 0.0),
    (0.0, -0.05, 0.0),
    (0.0, -0.15, 0.0),
)
ARM7_INIT_QPOS = (0.0, -0.5, 0.0, 0.2, 0.0, 1.6, 0.0)  # peg tilted down, tip ~0.2 above the table


def peg2d() -> Task:
    holes = _ring(PEG2D_HOLE_CENTER, PEG2D_REGION_RADIUS, 4, "xz")
    tests = _disk_grid(PEG2D_HOLE_CENTER, PEG2D_REGION_RADIUS, "xz")
    return Task(
        name="peg2d",
        model_file="peg2d.xml",
        horizon=800,
        dt=0.01,
        substeps=5,
        nq=3,
        nu=2,
        conditions=tuple(Condition(hole_pos=h, init_qpos=PEG2D_INIT_QPOS) for h in holes),
        test_conditions=tuple(Condition(hole_pos=h, init_qpos=PEG2D_INIT_QPOS) for h in tests),
        gravcomp_bodies=("link1", "link2"),  # not the peg: it hangs from the passive wrist
        description=(
            "Planar 2-link arm (shoulder, elbow actuated) with a 0.5-long peg hanging from a"
            " passive wrist; insert it into a slot. dX 6, dU 2, 8 s at 100 Hz; 4 hole"
            " positions on a circle of radius 0.2 in the arm plane."
        ),
    )


def peg3d() -> Task:
    holes = _ring(PEG3D_HOLE_CENTER, PEG3D_REGION_RADIUS, 4, "xy")
    tests = _disk_grid(PEG3D_HOLE_CENTER, PEG3D_REGION_RADIUS, "xy")
    return Task(
        name="peg3d",
        model_file="peg3d.xml",
        horizon=800,
        dt=0.01,
        substeps=5,
        nq=6,
        nu=6,
        conditions=tuple(Condition(hole_pos=h, init_qpos=PEG3D_INIT_QPOS) for h in holes),
        test_conditions=tuple(Condition(hole_pos=h, init_qpos=PEG3D_INIT_QPOS) for h in tests),
        gravcomp_bodies=("upper_arm", "forearm", "hand"),
        description=(
            "6-DoF arm (3 shoulder, 1 elbow, 2 wrist) with a rigid 0.5-long peg; insert it"
            " into a square hole. dX 12, dU 6, 8 s at 100 Hz; 4 hole positions on a circle"
            " of radius 0.1 on the table."
        ),
    )


def arm7_peg() -> Task:
    def cond(off):
        return Condition(hole_pos=ARM7_HOLE_POS, base_offset=off, init_qpos=ARM7_INIT_QPOS)

    return Task(
        name="arm7_peg",
        model_file="arm7.xml",
        horizon=100,
        dt=0.05,
        substeps=10,
        nq=7,
        nu=7,
        conditions=tuple(cond(o) for o in ARM7_BASE_OFFSETS),
        test_conditions=tuple(cond(o) for o in ARM7_TEST_BASE_OFFSETS),
        ee_velocities=True,
        ee_in_state=True,
        gravcomp_bodies=("shoulder", "upper_arm", "forearm", "hand"),
        description=(
            "7-DoF PR2-style arm with a 0.5-long peg; x = [qpos 7, qvel 7, 2 peg points 6,"
            " their velocities 6] (26-D), dU 7, T 100 at 20 Hz; 4 base offsets."
        ),
    )


TASKS = {"peg2d": peg2d, "peg3d": peg3d, "arm7_peg": arm7_peg}
