"""Visual scene variants: the paper's test conditions with distractors (Section 6.2:
clutter, other colours and textures, other lighting), as changes to a compiled model
that leave its physics alone (colours, transparency and lights only).

A condition names its scene (`Condition.scene`); `SceneSetter.apply` puts the model in
that scene, restoring the nominal look first, so conditions can come in any order.

- "plain": the model as written;
- "clutter": shows the model's `clutter_*` geoms (visual only: no contacts);
- "colours": the target object (the task's hole body) and the table recoloured, the
  striped mat under the target shown;
- "lighting": the lights dimmer, warmer and from the side.
"""

from __future__ import annotations

import mujoco
import numpy as np

SCENES = ("plain", "clutter", "colours", "lighting")

_TARGET_COLOUR = (0.2, 0.75, 0.35, 1.0)
_TABLE_COLOUR = (0.45, 0.5, 0.6, 1.0)
_LIGHT_DIFFUSE = (0.5, 0.42, 0.3)
_LIGHT_DIR = (0.35, 0.3, -0.89)


class SceneSetter:
    """Applies scenes to one model; remembers its nominal colours and lights."""

    def __init__(self, model: mujoco.MjModel, target_body: int | None) -> None:
        self.model = model
        self._rgba = model.geom_rgba.copy()
        self._light_diffuse = model.light_diffuse.copy()
        self._light_dir = model.light_dir.copy()
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
                 for g in range(model.ngeom)]
        self._clutter = np.array([n.startswith("clutter_") for n in names])
        self._mat = np.array([n == "clutter_mat" for n in names])
        self._table = np.array([n == "table" for n in names])
        self._target = (np.zeros(model.ngeom, bool) if target_body is None
                        else model.geom_bodyid == target_body)

    def apply(self, scene: str) -> None:
        if scene not in SCENES:
            raise ValueError(f"scene {scene!r}: choose one of {', '.join(SCENES)}")
        m = self.model
        m.geom_rgba[:] = self._rgba
        m.light_diffuse[:] = self._light_diffuse
        m.light_dir[:] = self._light_dir
        if scene in ("clutter", "colours") and not self._clutter.any():
            raise ValueError(f"scene {scene!r} needs clutter_* geoms in the model")
        if scene == "clutter":
            m.geom_rgba[self._clutter & ~self._mat, 3] = 1.0
        elif scene == "colours":
            m.geom_rgba[self._target] = _TARGET_COLOUR
            m.geom_rgba[self._table] = _TABLE_COLOUR
            m.geom_rgba[self._mat, 3] = 1.0
        elif scene == "lighting":
            m.light_diffuse[:] = _LIGHT_DIFFUSE
            direction = np.asarray(_LIGHT_DIR)
            m.light_dir[:] = direction / np.linalg.norm(direction)
