"""The octopus arm (Section 6.1): six muscle chambers, its tip to one of two targets."""

from __future__ import annotations

from visuomotor.envs.registry import register_task
from visuomotor.envs.task import Condition, CostParams, Task

# octopus: state [base angle, 12 corners' x and y displacements from rest, velocities];
# the tip is the outer corner of the last chamber's dorsal edge (at rest (1.5, 0.05)).
OCTOPUS_TARGETS = ((1.1, 0.5, 0.0), (1.1, -0.5, 0.0))
OCTOPUS_TEST_TARGETS = ((0.9, 0.7, 0.0), (1.3, -0.3, 0.0))


@register_task("octopus")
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
