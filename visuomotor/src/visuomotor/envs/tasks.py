"""Task definitions: model, horizon, conditions, cost parameters and success test.

Units are metres, seconds, newton-metres. A `Task` is a frozen description; `make_agent`
builds the MuJoCo agent that simulates it. Conditions place the hole (peg tasks) or
offset the arm base (arm7_peg); each one also fixes the initial joint configuration.

Two kinds of goal: "reach" (the peg tasks: the peg tip to the hole bottom, an
end-effector cost) and "travel" (the swimmer: cover `goal_distance` metres along +x in
the episode, a cost on the forward velocity; qpos[0] is then the root's x slide).
Either way `distance` is what is left to do (metres from the hole, or metres short of
the goal distance; the whole goal distance for a walker that has fallen), so learning
curves and success thresholds read the same.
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
    scene: how the scene looks (envs/scenes.py: "plain", or a distractor variant); it
        changes camera images only, never the physics.
    """

    init_qpos: tuple[float, ...]
    hole_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    init_qvel: tuple[float, ...] | None = None
    scene: str = "plain"

    def __post_init__(self):
        object.__setattr__(self, "hole_pos", _vec(self.hole_pos))
        object.__setattr__(self, "base_offset", _vec(self.base_offset))
        object.__setattr__(self, "init_qpos", _vec(self.init_qpos))
        if self.init_qvel is not None:
            object.__setattr__(self, "init_qvel", _vec(self.init_qvel))


@dataclass(frozen=True)
class CostParams:
    """c(x, u) = 1/2 wu |u|^2 + wp rho(d), d = ee_weights * (ee - target), with
    rho(d) = l2/2 |d|^2 + l1 sqrt(alpha + |d|^2)  (penalty "l12", the simulated tasks) or
    rho(d) = l2 |d|^2 + log log(alpha + |d|^2)  (penalty "log", the visuomotor tasks).

    ee_weights has one entry per ee dimension: 1 on points, 0 on point velocities.
    state_weights / state_target (dX entries each, or empty: none) add
    1/2 sum_i w_i (x_i - target_i)^2, e.g. the swimmer's 1/2 wv (v_x - 2)^2.
    """

    wu: float = 1e-6
    wp: float = 1.0
    alpha: float = 1e-5
    l1: float = 1.0
    l2: float = 1.0
    penalty: str = "l12"
    log: float = 1.0  # the "log" penalty's weight on log(alpha + |d|^2)
    ee_weights: tuple[float, ...] = ()
    state_weights: tuple[float, ...] = ()
    state_target: tuple[float, ...] = ()


@dataclass(frozen=True)
class Task:
    name: str
    model_file: str  # file name under assets/
    horizon: int  # T, control steps per episode
    dt: float  # seconds per control step
    substeps: int  # physics steps per control step (timestep = dt / substeps)
    nq: int  # joints (hinges and slides): qpos and qvel are nq-dimensional
    nu: int  # actuators = dU
    conditions: tuple[Condition, ...]
    test_conditions: tuple[Condition, ...] = ()
    ee_sites: tuple[str, ...] = ("peg_tip", "peg_base")  # ee_sites[0] is the peg tip
    ee_velocities: bool = False  # append the points' velocities to ee
    ee_in_state: bool = False  # append ee to x
    gravity_compensation: bool = True  # cancel gravity on gravcomp_bodies
    gravcomp_bodies: tuple[str, ...] = ()
    hole_body: str | None = "hole"  # None: no hole (travel tasks)
    base_body: str | None = "base"
    goal: str = "reach"  # or "travel" (module docstring)
    goal_distance: float = 0.0  # travel: metres along +x to cover in the episode
    fall_height: float | None = None  # travel: a root (qpos[1]) below this has fallen
    peg_length: float = 0.5
    hole_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)  # out of the hole, unit
    #: Where each ee point is, from the hole bottom, when the task is done; empty: the
    #: points evenly spaced from the hole bottom (tip) up the hole axis (peg_length).
    target_offsets: tuple[tuple[float, float, float], ...] = ()
    success_threshold: float = 0.1  # tip-to-hole-bottom distance for success
    cost: CostParams = field(default_factory=CostParams)
    #: The cost a demonstration is made on (`visuomotor.demonstrations`; None: `cost`).
    #: The paper's walker demonstration came from elsewhere and its cost is not the
    #: task's: ours is iLQG's, on a cost that also holds the torso up.
    demonstration_cost: CostParams | None = None
    camera: str = "view"
    #: "mujoco": the model's own fluid (its density and viscosity); "resistive": linear
    #: drag on `drag_bodies`, `drag_normal` across a link and `drag_tangent` along it (N s/m
    #: per metre of link, links `drag_length` long; envs/resistive_drag.py), instead.
    fluid: str = "mujoco"
    drag_bodies: tuple[str, ...] = ()
    drag_normal: float = 0.0
    drag_tangent: float = 0.0
    drag_length: float = 1.0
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
        """Target ee vector (dE,): the hole bottom plus `target_offsets`, or else tip at
        the hole bottom, base peg_length up the hole axis, further points (if any) spread
        evenly between them; velocities zero."""
        bottom = self.hole_bottom(condition)
        P = self.num_points
        if self.target_offsets:
            offsets = np.asarray(self.target_offsets, dtype=np.float64)
            if offsets.shape != (P, 3):
                raise ValueError(f"task {self.name!r}: target_offsets has shape "
                                 f"{offsets.shape}, want ({P}, 3) for its {P} ee points")
        else:
            axis = np.asarray(self.hole_axis, dtype=np.float64)
            fractions = np.linspace(0.0, 1.0, P) if P > 1 else np.zeros(1)
            offsets = self.peg_length * fractions[:, None] * axis[None, :]
        points = bottom[None, :] + offsets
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

    def step_cost(self, ee: np.ndarray, u: np.ndarray, condition: int | Condition,
                  x: np.ndarray | None = None) -> float:
        """Reference (numpy) evaluation of the per-step cost c(x_t, u_t) (x is needed
        only by tasks with a state cost)."""
        c = self.cost
        if c.penalty not in ("l12", "log"):
            raise ValueError(f"unknown penalty {c.penalty!r}")
        u = np.asarray(u, dtype=np.float64)
        total = 0.5 * c.wu * float(u @ u)
        if c.wp > 0:
            d = self.ee_weights() * (np.asarray(ee) - self.target(condition))
            d2 = float(d @ d)
            if c.penalty == "l12":
                total += c.wp * (0.5 * c.l2 * d2 + c.l1 * np.sqrt(c.alpha + d2))
            else:
                total += c.wp * (c.l2 * d2 + c.log * np.log(c.alpha + d2))
        if c.state_weights:
            if x is None:
                raise ValueError(f"task {self.name!r} has a state cost: pass x")
            z = np.asarray(x, dtype=np.float64) - np.asarray(c.state_target)
            total += 0.5 * float(np.asarray(c.state_weights) @ (z * z))
        return total

    def distance(self, obs: Observation, condition: int | Condition | None = None) -> float:
        """What is left to do at `obs`, in metres: reach tasks, the distance from the peg
        tip (first ee point) to the hole bottom of the condition (default: the
        observation's own condition index); travel tasks, how far the root is short of
        `goal_distance` along +x from where the condition starts (0 once there)."""
        cond = obs.condition if condition is None else condition
        if self.goal == "travel":
            if self.fallen(obs):  # it will not get up: none of the way counts
                return self.goal_distance
            return max(0.0, self.goal_distance - self.travelled(obs, cond))
        return float(np.linalg.norm(np.asarray(obs.ee[:3]) - self.hole_bottom(cond)))

    def fallen(self, obs: Observation) -> bool:
        """Travel tasks with a `fall_height`: the root is below it."""
        return self.fall_height is not None and float(obs.x[1]) < self.fall_height

    def travelled(self, obs: Observation, condition: int | Condition | None = None) -> float:
        """Travel tasks: metres the root has moved along +x since the condition's start."""
        cond = self._condition(obs.condition if condition is None else condition)
        return float(obs.x[0] - cond.init_qpos[0])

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

    def __post_init__(self):
        if self.goal not in ("reach", "travel"):
            raise ValueError(f"task {self.name!r}: goal must be 'reach' or 'travel', "
                             f"not {self.goal!r}")
        if self.fluid not in ("mujoco", "resistive"):
            raise ValueError(f"task {self.name!r}: fluid must be 'mujoco' or 'resistive', "
                             f"not {self.fluid!r}")
        if self.fluid == "resistive" and not self.drag_bodies:
            raise ValueError(f"task {self.name!r}: fluid 'resistive' needs drag_bodies "
                             f"(the links the drag acts on); only the swimmer has them")
        for name in ("state_weights", "state_target"):
            values = getattr(self.cost, name)
            if values and len(values) != self.dX:
                raise ValueError(f"task {self.name!r}: cost.{name} has {len(values)} "
                                 f"entries, want dX = {self.dX}")

    def make_agent(self, **kwargs) -> MujocoAgent:
        from visuomotor.envs.mujoco_agent import MujocoAgent

        return MujocoAgent(self, **kwargs)


# -- the tasks --------------------------------------------------------------------------


def _along_surface(center, offsets) -> list[np.ndarray]:
    """Holes in one table surface, at lateral (x) offsets from `center`."""
    return [np.asarray(center, dtype=np.float64) + np.array([dx, 0.0, 0.0]) for dx in offsets]


def _in_disc(center, radius: float, n: int, seed: int) -> list[np.ndarray]:
    """n points drawn uniformly in the horizontal disc of `radius` around `center` (a
    fixed draw: the task is the same in every run)."""
    rng = np.random.default_rng(seed)
    r = radius * np.sqrt(rng.uniform(size=n))
    a = rng.uniform(0.0, 2 * np.pi, size=n)
    return [np.asarray(center, dtype=np.float64) + np.array([ri * np.cos(ai), ri * np.sin(ai), 0.0])
            for ri, ai in zip(r, a, strict=True)]


# peg2d: planar; state [shoulder, elbow, wrist (passive), their velocities].
# The paper (Appendix B.1): "four equally spaced starting states in a 20 cm region for the
# 2D arm", the shoulder moved relative to the hole; the network's holes lie in a region
# of radius 0.2, 4 for training and 4 new for testing, all in one surface (Figure 5: the
# blind network's end effector "follows the surface to find the slot"). So: one table
# height, the 4 training holes equally spaced over 20 cm, the 4 new ones two between
# them and two beyond them, inside the 0.2 region.
PEG2D_HOLE_CENTER = (0.6, 0.0, -1.0)
PEG2D_REGION_RADIUS = 0.2
PEG2D_HOLE_OFFSETS = (-0.1, -0.1 / 3, 0.1 / 3, 0.1)
PEG2D_TEST_HOLE_OFFSETS = (-0.15, -0.2 / 3, 0.2 / 3, 0.15)
# The peg starts hanging straight down over the centre of the hole region, its tip 0.45
# above the table top (starting off to one side, every condition began with a long
# lateral swing of the passive peg).
PEG2D_INIT_QPOS = (-1.3374, 2.0314, -0.6939)  # tip (0.6, -0.3), base (0.6, 0.2)

# peg3d: 6 DoF; the paper: "four random starting states in a 10 cm radius for the 3D
# arm"; networks: holes in a region of radius 0.1. All in the table plane.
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
    holes = _along_surface(PEG2D_HOLE_CENTER, PEG2D_HOLE_OFFSETS)
    tests = _along_surface(PEG2D_HOLE_CENTER, PEG2D_TEST_HOLE_OFFSETS)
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
            " passive wrist; insert it into a slot. dX 6, dU 2, 8 s at 100 Hz; 4 training"
            " holes equally spaced over 20 cm of one table surface, 4 new ones for the"
            " network within 0.2 of the centre."
        ),
    )


def peg3d() -> Task:
    holes = _in_disc(PEG3D_HOLE_CENTER, PEG3D_REGION_RADIUS, 4, seed=0)
    tests = _in_disc(PEG3D_HOLE_CENTER, PEG3D_REGION_RADIUS, 4, seed=1)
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
            " into a square hole. dX 12, dU 6, 8 s at 100 Hz; 4 training holes drawn within"
            " 0.1 of the centre of the table, 4 new ones for the network."
        ),
    )


def _arm7_task(**fields) -> Task:
    """A task of the 7-DoF arm (arm7.xml, arm7_cube.xml): T 100 at 20 Hz as on the PR2,
    its points and their velocities in the state, its links gravity compensated."""
    return Task(horizon=100, dt=0.05, substeps=10, nq=7, nu=7, ee_velocities=True,
                ee_in_state=True, gravcomp_bodies=("shoulder", "upper_arm", "forearm", "hand"),
                **fields)


def arm7_peg() -> Task:
    def cond(off):
        return Condition(hole_pos=ARM7_HOLE_POS, base_offset=off, init_qpos=ARM7_INIT_QPOS)

    return _arm7_task(
        name="arm7_peg",
        model_file="arm7.xml",
        conditions=tuple(cond(o) for o in ARM7_BASE_OFFSETS),
        test_conditions=tuple(cond(o) for o in ARM7_TEST_BASE_OFFSETS),
        description=(
            "7-DoF PR2-style arm with a 0.5-long peg; x = [qpos 7, qvel 7, 2 peg points 6,"
            " their velocities 6] (26-D), dU 7, T 100 at 20 Hz; 4 base offsets."
        ),
    )


# arm7_cube: the shape-sorting cube (the paper's visuomotor task): its position varies
# over a 16 x 10 cm region of the table, nine training positions on a 3 x 3 grid.
CUBE_CENTER = (0.6, 0.0, -0.7)  # the hole bottom at the region's centre
CUBE_REGION = (0.16, 0.10)  # x by y
CUBE_BLOCK_LENGTH = 0.12
# Block vertical over the region's centre, its bottom 0.14 above the cube's top.
CUBE_INIT_QPOS = (0.0, -0.1107, 0.0, 1.3565, 0.0, 0.3253, 0.0)
# The block's tip, top centre and top corner once inserted (the corner fixes its roll).
CUBE_TARGET_OFFSETS = ((0.0, 0.0, 0.0), (0.0, 0.0, CUBE_BLOCK_LENGTH),
                       (0.02, 0.02, CUBE_BLOCK_LENGTH))


def _cube_positions(fractions_x, fractions_y):
    """Cube hole bottoms at fractions (-1..1) of the region's half sizes."""
    cx, cy, cz = CUBE_CENTER
    hx, hy = CUBE_REGION[0] / 2, CUBE_REGION[1] / 2
    return [(cx + fx * hx, cy + fy * hy, cz) for fx in fractions_x for fy in fractions_y]


def arm7_cube() -> Task:
    def cond(pos, scene="plain"):
        return Condition(hole_pos=pos, init_qpos=CUBE_INIT_QPOS, scene=scene)

    train = _cube_positions((-1.0, 0.0, 1.0), (-1.0, 0.0, 1.0))
    new = _cube_positions((-0.5, 0.5), (-0.5, 0.5))
    distractor_positions = (train[0], train[4], train[8])  # two corners and the centre
    tests = [cond(p) for p in new] + [cond(p, scene) for scene in ("clutter", "colours",
                                                                     "lighting")
                                      for p in distractor_positions]
    return _arm7_task(
        name="arm7_cube",
        model_file="arm7_cube.xml",
        conditions=tuple(cond(p) for p in train),
        test_conditions=tuple(tests),
        ee_sites=("peg_tip", "peg_base", "peg_side"),
        peg_length=CUBE_BLOCK_LENGTH,
        target_offsets=CUBE_TARGET_OFFSETS,
        success_threshold=0.02,  # the block's bottom within 2 cm of the hole's (6 cm deep)
        # The paper's: wl2 d^2 + wlog log(d^2 + alpha) + wu |u|^2, wl2 1e-3, wlog 1,
        # wu 1e-2 (our action term is 1/2 wu |u|^2, hence 2e-2).
        cost=CostParams(wu=2e-2, wp=1.0, alpha=1e-5, l2=1e-3, log=1.0, penalty="log"),
        description=(
            "Shape-sorting cube: the 7-DoF arm inserts a square block (4 cm, 12 cm long) into"
            " the 6 cm hole of a cube placed over a 16 x 10 cm region; x = [qpos 7, qvel 7,"
            " 3 block points 9, their velocities 9] (32-D), dU 7, T 100 at 20 Hz; 9"
            " training positions (3 x 3 grid), tests: 4 new positions and 3 training"
            " positions in each distractor scene (clutter, colours, lighting)."
        ),
    )


# swimmer: state [x, y, heading, joint1, joint2, their velocities]; cost on v_x.
SWIMMER_TARGET_SPEED = 2.0
SWIMMER_GOAL_DISTANCE = 2.0  # the paper's bar: at least 2 m in the 20 s
# The body starts curled (a straight body needs a first stroke to break the symmetry);
# the held-out starts are curled differently.
SWIMMER_INIT_JOINTS = ((0.3, -0.3), (-0.3, 0.3))
SWIMMER_TEST_INIT_JOINTS = ((0.2, -0.4), (-0.4, 0.1))
# The fluid: linear anisotropic (resistive-force) drag, as the classic swimmer the
# paper's descends from (Coulom 2002; RLPy): normal 7.5 and tangential 0.3 N s/m per
# metre on 1 kg, 1 m links, i.e. 25:1 and a drag-to-mass ratio of 7.5 per second. Our
# links are 1 m and 8.38 kg (capsules of water's density), so the same time constants
# take 7.5 x 8.38 across a link and a 25th of that along it. (Until 2026-12-21: MuJoCo's
# quadratic water by default, and a resistive option at 30 / 3, i.e. 10:1 and 3.6 per
# second; MuJoCo's water stays as the task option fluid = "mujoco".)
SWIMMER_LINK_MASS = 8.37758  # kg, what MuJoCo computes for each link
SWIMMER_DRAG_NORMAL = 7.5 * SWIMMER_LINK_MASS
SWIMMER_DRAG_TANGENT = SWIMMER_DRAG_NORMAL / 25.0


def _state_cost(x_dim: int, wu: float, terms: dict[int, tuple[float, float]]) -> CostParams:
    """1/2 wu |u|^2 + 1/2 sum_i w_i (x_i - target_i)^2 over terms {i: (w_i, target_i)}."""
    weights, target = [0.0] * x_dim, [0.0] * x_dim
    for i, (w, t) in terms.items():
        weights[i], target[i] = w, t
    return CostParams(wu=wu, wp=0.0, state_weights=tuple(weights), state_target=tuple(target))


def _travel_task(**fields) -> Task:
    """A "travel" task: no hole, no arm base, no gravity compensation; success is the
    goal distance reached."""
    return Task(gravity_compensation=False, hole_body=None, base_body=None, goal="travel",
                success_threshold=1e-9, **fields)


def swimmer() -> Task:
    def cond(joints, heading=0.0):
        return Condition(init_qpos=(0.0, 0.0, heading, *joints))

    return _travel_task(
        name="swimmer",
        model_file="swimmer.xml",
        horizon=400,
        dt=0.05,
        substeps=5,
        nq=5,
        nu=2,
        conditions=tuple(cond(j) for j in SWIMMER_INIT_JOINTS),
        test_conditions=tuple(cond(j, h) for j, h in zip(SWIMMER_TEST_INIT_JOINTS, (0.2, -0.2),
                                                         strict=True)),
        ee_sites=("nose",),
        goal_distance=SWIMMER_GOAL_DISTANCE,
        # linear drag, 25x harder across a link than along it (task option fluid =
        # "mujoco": MuJoCo's quadratic ellipsoid drag instead; docs/benchmarks.md)
        fluid="resistive",
        drag_bodies=("head", "middle", "tail"),
        drag_normal=SWIMMER_DRAG_NORMAL,
        drag_tangent=SWIMMER_DRAG_TANGENT,
        # wv = 1 on qvel[0], the head's x velocity
        cost=_state_cost(10, wu=2e-5, terms={5: (1.0, SWIMMER_TARGET_SPEED)}),
        description=(
            "Three-link swimmer in a viscous fluid (linear drag 25x larger across the links"
            " than along them, 7.5 per second per unit mass, as the classic swimmer; or"
            " with fluid = 'mujoco' MuJoCo's ellipsoid model), two driven joints. dX 10,"
            " dU 2, 20 s at 20 Hz; cost 1/2 wu |u|^2 + 1/2 wv (v_x - 2)^2, wu 2e-5, wv 1;"
            " goal: at least 2 m along +x."
        ),
    )


# octopus: state [base angle, 12 corners' x and y displacements from rest, velocities];
# the tip is the outer corner of the last chamber's dorsal edge (at rest (1.5, 0.05)).
OCTOPUS_TARGETS = ((1.1, 0.5, 0.0), (1.1, -0.5, 0.0))
OCTOPUS_TEST_TARGETS = ((0.9, 0.7, 0.0), (1.3, -0.3, 0.0))


def octopus() -> Task:
    return Task(
        name="octopus",
        model_file="octopus.xml",
        horizon=100,
        dt=0.05,
        substeps=10,
        nq=25,
        nu=19,
        conditions=tuple(Condition(hole_pos=p, init_qpos=(0.0,) * 25) for p in OCTOPUS_TARGETS),
        test_conditions=tuple(Condition(hole_pos=p, init_qpos=(0.0,) * 25)
                              for p in OCTOPUS_TEST_TARGETS),
        ee_sites=("tip",),
        gravity_compensation=False,
        hole_body="target",
        base_body=None,
        success_threshold=0.1,
        cost=CostParams(wu=1e-3, wp=1.0),
        description=(
            "Octopus arm (envs/octopus_model.py): six four-sided chambers whose 18 edges"
            " are muscles (contract u > 0, relax u < 0) and whose inner edge turns about"
            " its fixed centre; 25 DoF, dX 50, dU 19, 5 s at 20 Hz in water; cost 1/2 wu"
            " |u|^2 + wp l12(tip - target), wu 1e-3, wp 1; two targets, 0.6-0.7 m from"
            " the tip at rest."
        ),
    )


# walker: state [x, z (the root height), pitch, hips, knees, ankles, their velocities].
WALKER_TARGET_SPEED = 2.1
WALKER_TARGET_HEIGHT = 1.1
WALKER_STANDING = (0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def _standing(pitch=0.0, hip_left=0.0, hip_right=0.0):
    q = list(WALKER_STANDING)
    q[2], q[3], q[6] = pitch, hip_left, hip_right
    return tuple(q)


def walker() -> Task:
    # The paper's cost (Appendix B.1): 1/2 wu |u|^2 + 1/2 wv (v_x - 2.1)^2 +
    # 1/2 wh (p_y - 1.1)^2, wu 1e-4, wv 1, wh 1.
    cost = _state_cost(18, wu=1e-4, terms={
        9: (1.0, WALKER_TARGET_SPEED),  # wv: qvel[0], forward speed
        1: (1.0, WALKER_TARGET_HEIGHT),  # wh: qpos[1], root height
    })
    # The demonstration's (iLQG's) cost: on the paper's, iLQG's optimum lurches forward
    # and falls; holding the root height (100) and the torso upright (10) it walks.
    demonstration_cost = _state_cost(18, wu=1e-4, terms={
        9: (1.0, WALKER_TARGET_SPEED), 1: (100.0, WALKER_TARGET_HEIGHT), 2: (10.0, 0.0)})
    tests = (  # leaning, stepping or pushed starts, none seen in training
        Condition(init_qpos=_standing(pitch=0.02)),
        Condition(init_qpos=_standing(pitch=-0.02)),
        Condition(init_qpos=_standing(hip_left=-0.05, hip_right=0.05)),
        Condition(init_qpos=WALKER_STANDING, init_qvel=(0.1,) + (0.0,) * 8),
    )
    return _travel_task(
        name="walker",
        model_file="walker.xml",
        horizon=500,
        dt=0.01,
        substeps=5,
        nq=9,
        nu=6,
        conditions=(Condition(init_qpos=WALKER_STANDING),),
        test_conditions=tests,
        ee_sites=("torso_top",),
        goal_distance=5.0,  # 5 s: an average of 1 m/s, half the target speed
        fall_height=0.7,
        cost=cost,
        demonstration_cost=demonstration_cost,
        description=(
            "Planar 7-link biped (torso, thighs, shins, feet), six driven joints. dX 18,"
            " dU 6, 5 s at 100 Hz; cost 1/2 wu |u|^2 + 1/2 wv (v_x - 2.1)^2 + 1/2 wh"
            " (z - 1.1)^2 (wu 1e-4, wv 1, wh 1, the paper's); its demonstration is made"
            " with wh 100 and 1/2 10 pitch^2; starts standing; fallen below a root height"
            " of 0.7 m."
        ),
    )


TASKS = {"peg2d": peg2d, "peg3d": peg3d, "arm7_peg": arm7_peg, "arm7_cube": arm7_cube,
         "octopus": octopus, "swimmer": swimmer, "walker": walker}
