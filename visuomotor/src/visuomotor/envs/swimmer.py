"""The swimmer (Section 6.1): three links in a viscous fluid, cost on the forward speed."""

from __future__ import annotations

from visuomotor.envs.registry import register_task
from visuomotor.envs.task import Condition, Task, state_cost, travel_task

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


@register_task("swimmer")
def swimmer() -> Task:
    def cond(joints, heading=0.0):
        return Condition(init_qpos=(0.0, 0.0, heading, *joints))

    return travel_task(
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
        cost=state_cost(10, wu=2e-5, terms={5: (1.0, SWIMMER_TARGET_SPEED)}),
        description=(
            "Three-link swimmer in a viscous fluid (linear drag 25x larger across the links"
            " than along them, 7.5 per second per unit mass, as the classic swimmer; or"
            " with fluid = 'mujoco' MuJoCo's ellipsoid model), two driven joints. dX 10,"
            " dU 2, 20 s at 20 Hz; cost 1/2 wu |u|^2 + 1/2 wv (v_x - 2)^2, wu 2e-5, wv 1;"
            " goal: at least 2 m along +x."
        ),
    )
