"""Importing Ray the way every Ray user here needs it (the rollout actors of
`sampling.on_ray`, the runs of `reproduce.comparison`).

Ray workers run in the driver's environment (this machine's, or the one the cluster was
started in): Ray's uv integration, on by default under `uv run`, would make every
worker run `uv run` again (a sync and a rebuild of the workspace) before it starts, and
fails where the workspace is not writable. Ray reads the switch when it is imported, so
it is set before that; export RAY_ENABLE_UV_RUN_RUNTIME_ENV=1 to keep it on.
"""

from __future__ import annotations

import os


def import_ray():
    """The `ray` module, imported with the uv integration off (module docstring)."""
    os.environ.setdefault("RAY_ENABLE_UV_RUN_RUNTIME_ENV", "0")
    import ray

    return ray
