"""Visual scene variants: the paper's test conditions with distractors (Section 6.2) and
the randomised scenes of pose pretraining, as changes to a compiled model that leave its
physics alone (colours, materials, lights and where the visual-only clutter stands).

A condition names its scene (`Condition.scene`); `SceneSetter.apply` puts the model in
that scene, restoring the nominal look first, so conditions can come in any order.

- "plain": the model as written;
- "distractors": the paper's test (Section 6.2, the cube): the backdrop (floor) and the
  lighting changed, clutter on the table at least 10 cm from the target (`CLEARANCE`),
  the target's colour unchanged;
- "clutter": the model's `clutter_*` geoms where the model puts them (visual only: no
  contacts): 11 cm from the cube at the closest, and in the camera's line to it (in
  front of it and behind it in the image): harder than the paper's;
- "colours": the target object (the task's hole body) and the table recoloured, the
  striped mat under the target shown: harder than the paper's (the target changes);
- "lighting": the lights dimmer, warmer and from the side;
- "random:<seed>": domain randomisation for pose pretraining (`randomise`): every
  colour but the target's, the table's and floor's materials, the lights, and the
  clutter shown, recoloured and moved at random (at least `CLEARANCE` from the target);
  one seed, one scene.
"""

from __future__ import annotations

import mujoco
import numpy as np

SCENES = ("plain", "distractors", "clutter", "colours", "lighting")
RANDOM_PREFIX = "random:"
#: The least gap (m) between any clutter and the target's footprint where the scene
#: keeps clutter away from the target ("distractors", "random:<seed>").
CLEARANCE = 0.10

_TARGET_COLOUR = (0.2, 0.75, 0.35, 1.0)
_TABLE_COLOUR = (0.45, 0.5, 0.6, 1.0)
_LIGHT_DIFFUSE = (0.5, 0.42, 0.3)
_LIGHT_DIR = (0.35, 0.3, -0.89)
# "distractors": a darker, bluish floor, a softer light from the other side, and the
# clutter around the target (offsets from its centre, out of the camera's line to it).
_BACKDROP_COLOUR = (0.35, 0.45, 0.65, 1.0)
_DISTRACTOR_LIGHT_DIFFUSE = (0.6, 0.6, 0.55)
_DISTRACTOR_LIGHT_DIR = (-0.3, 0.5, -0.81)
_DISTRACTOR_OFFSETS = {"clutter_mug": (0.15, 0.30), "clutter_box": (-0.18, -0.32),
                       "clutter_ball": (-0.32, 0.05), "clutter_bottle": (-0.24, 0.30)}


def random_scene(seed: int) -> str:
    """The name of the randomised scene drawn from `seed`."""
    return f"{RANDOM_PREFIX}{int(seed)}"


def _random_seed(scene: str) -> int | None:
    if not scene.startswith(RANDOM_PREFIX):
        return None
    try:
        return int(scene[len(RANDOM_PREFIX):])
    except ValueError:
        return None


class SceneSetter:
    """Applies scenes to one model; remembers its nominal colours, materials, lights and
    clutter positions."""

    def __init__(self, model: mujoco.MjModel, target_body: int | None) -> None:
        self.model = model
        self._target_body = target_body
        self._rgba = model.geom_rgba.copy()
        self._matid = model.geom_matid.copy()
        self._mat_rgba = model.mat_rgba.copy()
        self._geom_pos = model.geom_pos.copy()
        self._light = {k: getattr(model, k).copy() for k in
                       ("light_diffuse", "light_dir", "light_ambient", "light_specular")}
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
                 for g in range(model.ngeom)]
        self._names = names
        self._clutter = np.array([n.startswith("clutter_") for n in names])
        self._mat = np.array([n == "clutter_mat" for n in names])
        self._objects = np.flatnonzero(self._clutter & ~self._mat)
        self._table = np.array([n == "table" for n in names])
        self._floor = np.array([n == "floor" for n in names])
        self._target = (np.zeros(model.ngeom, bool) if target_body is None
                        else model.geom_bodyid == target_body)

    def apply(self, scene: str) -> None:
        seed = _random_seed(scene)
        if scene not in SCENES and seed is None:
            raise ValueError(f"scene {scene!r}: choose one of {', '.join(SCENES)} or "
                             f"{RANDOM_PREFIX}<integer seed>")
        m = self.model
        m.geom_rgba[:] = self._rgba
        m.geom_matid[:] = self._matid
        m.mat_rgba[:] = self._mat_rgba
        m.geom_pos[:] = self._geom_pos
        for key, value in self._light.items():
            getattr(m, key)[:] = value
        needs_clutter = scene in ("clutter", "colours", "distractors") or seed is not None
        if needs_clutter and not self._clutter.any():
            raise ValueError(f"scene {scene!r} needs clutter_* geoms in the model")
        if seed is not None:
            self._randomise(np.random.default_rng(seed))
        elif scene == "distractors":
            self._distractors()
        elif scene == "clutter":
            m.geom_rgba[self._objects, 3] = 1.0
        elif scene == "colours":
            m.geom_rgba[self._target] = _TARGET_COLOUR
            m.geom_rgba[self._table] = _TABLE_COLOUR
            m.geom_rgba[self._mat, 3] = 1.0
        elif scene == "lighting":
            m.light_diffuse[:] = _LIGHT_DIFFUSE
            m.light_dir[:] = _unit(_LIGHT_DIR)

    # -- the target's footprint and the clutter's distance to it -----------------------
    def target_footprint(self) -> tuple[np.ndarray, np.ndarray]:
        """(centre (2,), half sizes (2,)) of the target's geoms' box in the table plane
        (at the target body's current position)."""
        m = self.model
        centre = m.body_pos[self._target_body][:2]
        geoms = np.flatnonzero(self._target)
        low = np.min(m.geom_pos[geoms, :2] - m.geom_size[geoms, :2], axis=0)
        high = np.max(m.geom_pos[geoms, :2] + m.geom_size[geoms, :2], axis=0)
        return centre + (low + high) / 2, (high - low) / 2

    def clutter_gaps(self) -> dict[str, float]:
        """For each clutter object shown: the gap (m) in the table plane between its
        bounding circle and the target's footprint (negative: they overlap)."""
        m = self.model
        centre, half = self.target_footprint()
        gaps = {}
        for g in self._objects:
            if m.geom_rgba[g, 3] == 0:
                continue
            gaps[self._names[g]] = _gap(m.geom_pos[g, :2], self._radius(g), centre, half)
        return gaps

    def _radius(self, g: int) -> float:
        size = self.model.geom_size[g]
        if self.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            return float(np.hypot(size[0], size[1]))
        return float(size[0])  # sphere, cylinder, capsule: the radius

    # -- the scenes that move things ------------------------------------------------
    def _distractors(self) -> None:
        m = self.model
        centre, _ = self.target_footprint()
        for g in self._objects:
            offset = _DISTRACTOR_OFFSETS.get(self._names[g])
            if offset is not None:
                m.geom_pos[g, :2] = centre + offset
                m.geom_rgba[g, 3] = 1.0
        m.geom_rgba[self._floor] = _BACKDROP_COLOUR
        m.geom_matid[self._floor] = -1
        m.light_diffuse[:] = _DISTRACTOR_LIGHT_DIFFUSE
        m.light_dir[:] = _unit(_DISTRACTOR_LIGHT_DIR)

    def _randomise(self, rng: np.random.Generator) -> None:
        m = self.model
        others = ~self._target & ~self._mat
        m.geom_rgba[others, :3] = rng.uniform(0.05, 0.95, (int(others.sum()), 3))
        m.mat_rgba[:, :3] = rng.uniform(0.4, 1.0, (m.nmat, 3))
        for surface in (self._table, self._floor):  # untextured or any material
            m.geom_matid[surface] = rng.integers(-1, m.nmat)
        m.light_diffuse[:] = rng.uniform(0.25, 1.0, m.light_diffuse.shape)
        m.light_ambient[:] = rng.uniform(0.0, 0.3, m.light_ambient.shape)
        for i in range(m.nlight):  # from above, up to ~50 degrees off the vertical
            tilt = rng.uniform(-0.7, 0.7, 2)
            m.light_dir[i] = _unit((tilt[0], tilt[1], -1.0))
        self._scatter_clutter(rng)

    def _scatter_clutter(self, rng: np.random.Generator) -> None:
        """Each clutter object shown with probability 1/2 at a uniform place on the table
        at least `CLEARANCE` from the target (up to 50 draws, else hidden)."""
        m = self.model
        centre, half = self.target_footprint()
        table = int(np.flatnonzero(self._table)[0]) if self._table.any() else None
        if table is None:
            return
        table_centre, table_half = m.geom_pos[table, :2], m.geom_size[table, :2]
        for g in self._objects:
            if rng.random() < 0.5:
                continue
            radius = self._radius(g)
            for _ in range(50):
                xy = rng.uniform(table_centre - table_half + radius,
                                 table_centre + table_half - radius)
                if _gap(xy, radius, centre, half) >= CLEARANCE:
                    m.geom_pos[g, :2] = xy
                    m.geom_rgba[g, 3] = 1.0
                    break


def _gap(xy: np.ndarray, radius: float, centre: np.ndarray, half: np.ndarray) -> float:
    """The gap (m) between a circle (centre xy, `radius`) and the box (`centre`, `half`
    sizes) in the table plane; negative where they overlap."""
    outside = np.maximum(np.abs(xy - centre) - half, 0.0)
    return float(np.linalg.norm(outside) - radius)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)
