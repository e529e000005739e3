"""Offscreen rendering on the CPU (Mesa EGL) for every test that renders, and one JAX
compilation cache for the whole session and the processes it starts (CLI subprocesses,
Ray workers): most of a short test's time is XLA compiling functions that another test
compiled already. `.jax-cache/` in the repository (ignored by git) unless
VISUOMOTOR_JAX_CACHE says otherwise; a fresh checkout starts cold, as CI does."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
REPOSITORY = Path(__file__).resolve().parents[2]
os.environ.setdefault("VISUOMOTOR_JAX_CACHE", str(REPOSITORY / ".jax-cache"))

from visuomotor import compilation_cache  # noqa: E402  (after the environment is set)

compilation_cache.enable()
