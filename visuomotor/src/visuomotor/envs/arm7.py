"""The 7-DoF PR2-style arm's settings, shared by its peg and shape-sorting-cube tasks."""

from __future__ import annotations

from visuomotor.envs.task import Task


def arm7_task(**fields) -> Task:
    """A task of the 7-DoF arm (arm7.xml, arm7_cube.xml): T 100 at 20 Hz as on the PR2,
    its points and their velocities in the state, its links gravity compensated."""
    return Task(horizon=100, dt=0.05, substeps=10, nq=7, nu=7, ee_velocities=True,
                ee_in_state=True, gravcomp_bodies=("shoulder", "upper_arm", "forearm", "hand"),
                **fields)
