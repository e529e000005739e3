"""What the side-by-side benchmarks share: the data, and running each side in a fresh
subprocess of the same script (so that its time and peak memory are its own)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("CAPEVAL_COCO_DATA", REPO.parent / "shared" / "data" / "coco-val2014"))
DATASETS = {
    "heldout_human": ("captions_val2014_refs4.json", "results_val2014_heldout_human.json"),
    "fakecap1000": ("captions_val2014.json", "results_val2014_fakecap1000.json"),
    "mismatched": ("captions_val2014.json", "results_val2014_mismatched.json"),
}


def run_child(script: str, *args: str) -> dict:
    """Run `script --child ARGS` in a new interpreter; its last stdout line is JSON."""
    out = subprocess.run([sys.executable, script, "--child", *args], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def serve_child(args: list[str], children: dict[str, Callable[..., dict]]) -> None:
    """In a child: run the side named by `args[0]` with the rest, print its JSON."""
    kind, *rest = args
    print(json.dumps(children[kind](*rest)))
