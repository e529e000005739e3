"""Offscreen rendering on the CPU (Mesa EGL) for every test that renders, and one JAX
compilation cache for the session and the processes it starts (CLI subprocesses, Ray
workers), kept between sessions: a rerun loads what the last one compiled (the cube
pipeline test 101 s cold, 44 s warm). A fresh checkout starts cold, as CI does, and
gains little (the whole suite 1,766 s against 1,784 s without the cache).
`.jax-cache/` in the repository (ignored by git) unless VISUOMOTOR_JAX_CACHE says
otherwise; the demonstrations `cached_demonstration` keeps go under it too."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
REPOSITORY = Path(__file__).resolve().parents[2]
os.environ.setdefault("VISUOMOTOR_JAX_CACHE", str(REPOSITORY / ".jax-cache"))
# Demonstrations made by the tests stay out of the user's cache.
os.environ.setdefault("VISUOMOTOR_DEMONSTRATION_CACHE",
                      str(REPOSITORY / ".jax-cache" / "demonstrations"))

from visuomotor import compilation_cache  # noqa: E402  (after the environment is set)

compilation_cache.enable()
