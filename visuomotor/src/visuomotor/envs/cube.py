"""The shape-sorting cube (the paper's visuomotor task, Section 6.2) on the 7-DoF arm."""

from __future__ import annotations

from visuomotor.envs.arm7 import arm7_task
from visuomotor.envs.registry import register_task
from visuomotor.envs.task import Condition, CostParams, Task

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


@register_task("arm7_cube")
def arm7_cube() -> Task:
    def cond(pos, scene="plain"):
        return Condition(hole_pos=pos, init_qpos=CUBE_INIT_QPOS, scene=scene)

    train = _cube_positions((-1.0, 0.0, 1.0), (-1.0, 0.0, 1.0))
    new = _cube_positions((-0.5, 0.5), (-0.5, 0.5))
    distractor_positions = (train[0], train[4], train[8])  # two corners and the centre
    # "distractors" is the paper's test (Section 6.2); the other three are harder.
    scenes = ("distractors", "clutter", "colours", "lighting")
    tests = [cond(p) for p in new] + [cond(p, scene) for scene in scenes
                                      for p in distractor_positions]
    return arm7_task(
        name="arm7_cube",
        model_file="arm7_cube.xml",
        conditions=tuple(cond(p) for p in train),
        test_conditions=tuple(tests),
        ee_sites=("peg_tip", "peg_base", "peg_side"),
        peg_length=CUBE_BLOCK_LENGTH,
        target_offsets=CUBE_TARGET_OFFSETS,
        success_threshold=0.02,  # the block's bottom within 2 cm of the hole's (8 cm deep)
        # The paper's: wl2 d^2 + wlog log(d^2 + alpha) + wu |u|^2, wl2 1e-3, wlog 1,
        # wu 1e-2 (our action term is 1/2 wu |u|^2, hence 2e-2).
        cost=CostParams(wu=2e-2, wp=1.0, alpha=1e-5, l2=1e-3, log=1.0, penalty="log"),
        description=(
            "Shape-sorting cube: the 7-DoF arm inserts a square block (4 cm, 12 cm long) into"
            " the 6 cm hole (its mouth bevelled to 10 cm) of a cube placed over a 16 x 10 cm"
            " region; x = [qpos 7, qvel 7,"
            " 3 block points 9, their velocities 9] (32-D), dU 7, T 100 at 20 Hz; 9"
            " training positions (3 x 3 grid), tests: 4 new positions and 3 training"
            " positions in each distractor scene (the paper's distractors; clutter,"
            " colours, lighting)."
        ),
    )
