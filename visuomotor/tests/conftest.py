"""Offscreen rendering on the CPU (Mesa EGL) for every test that renders."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
