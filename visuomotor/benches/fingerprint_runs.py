"""Fingerprints of three fixed-seed runs, to show that a change kept behaviour.

Runs, single-threaded (XLA's CPU threads change the last digits):
  1. the README demo: `visuomotor train experiments/peg2d.toml` (20 iterations);
  2. guided policy search, 3 iterations each: BADMM (`experiments/peg2d_badmm.toml`),
     mirror descent (`peg2d_mdgps.toml`) and dual gradient descent (`peg2d_dgd.toml`);
  3. a reduced `visuomotor compare` grid (octopus, 15 steps; GPS, CEM with a sweep, RWR
     on a network; seeds 0 and 1; serial).
and prints one SHA-256 per metrics.jsonl, of its lines without the wall-clock fields
(`seconds`, `wall_time`). Run it on the code before a change and after it and compare
the two outputs; the commands and both outputs go in the change's note:

    uv run python visuomotor/benches/fingerprint_runs.py NEW_OUT
    git worktree add /tmp/old REV
    PYTHONPATH=/tmp/old/visuomotor/src uv run python \
        visuomotor/benches/fingerprint_runs.py OLD_OUT --repo /tmp/old
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

WALL_CLOCK = ("seconds", "wall_time")



def fingerprint(metrics: Path) -> str:
    """SHA-256 of the file's records with the wall-clock fields dropped, keys sorted."""
    digest = hashlib.sha256()
    for line in metrics.read_text().splitlines():
        record = {k: v for k, v in json.loads(line).items() if k not in WALL_CLOCK}
        digest.update(json.dumps(record, sort_keys=True).encode() + b"\n")
    return digest.hexdigest()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="an empty or new folder for the runs")
    parser.add_argument("--repo", type=Path, default=Path(__file__).resolve().parents[2],
                        help="the checkout whose experiments/ to run (default: this one)")
    args = parser.parse_args()
    if args.out.exists() and any(args.out.iterdir()):
        parser.error(f"{args.out} is not empty: pass a new folder")
    args.out.mkdir(parents=True, exist_ok=True)
    experiments = args.repo / "visuomotor" / "experiments"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"}
    cli = [sys.executable, "-m", "visuomotor.cli"]
    grid = experiments / "smoke" / "compare_tiny.toml"
    if not grid.exists():  # a checkout from before the file: the grid is the same
        grid = Path(__file__).resolve().parents[1] / "experiments" / "smoke" / grid.name
    commands = [
        [*cli, "train", str(experiments / "peg2d.toml"), "--runs-dir", str(args.out / "runs")],
        *([*cli, "train", str(experiments / f"peg2d_{method}.toml"), "--iterations", "3",
           "--runs-dir", str(args.out / "runs")] for method in ("badmm", "mdgps", "dgd")),
        [*cli, "compare", str(grid), "--out", str(args.out / "compare")],
    ]
    with (args.out / "runs.log").open("w") as log:  # the runs' own summaries
        for command in commands:
            flags = ["--quiet", *(["--no-video"] if "train" in command else [])]
            subprocess.run([*command, *flags], env=env, check=True, stdout=log)
    for metrics in sorted(args.out.rglob("metrics.jsonl")):
        print(f"{fingerprint(metrics)}  {metrics.relative_to(args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
