"""A run's folder: `runs/<name>/` with the resolved config, `metrics.jsonl`, controllers
and a checkpoint to resume from."""

from __future__ import annotations

import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from visuomotor.config import ExperimentConfig, from_dict
from visuomotor.files import replacing


def _same_but_iterations(a: ExperimentConfig, b: ExperimentConfig) -> bool:
    """Equal but for the number of iterations and where the rollouts run (which changes
    no sample)."""
    def without_iterations(c: ExperimentConfig) -> dict[str, Any]:
        d = c.to_dict()
        d["algorithm"].pop("iterations")
        d.pop("sampling")
        return d

    return without_iterations(a) == without_iterations(b)


@dataclass(frozen=True)
class Run:
    path: Path

    @classmethod
    def create(cls, runs_dir: str | os.PathLike[str], config: ExperimentConfig,
               resume: bool = False) -> Run:
        """The run folder for `config`; an existing one is an error unless `resume`."""
        path = Path(runs_dir) / config.name
        if path.exists() and not resume and any(path.iterdir()):
            raise FileExistsError(
                f"{path} already holds a run. Fix: pass --resume to continue it, "
                f"--name to start another, or delete the folder.")
        path.mkdir(parents=True, exist_ok=True)
        run = cls(path)
        if resume and run.config_path.exists() and not _same_but_iterations(run.config(), config):
            raise ValueError(f"{run.config_path} differs from the config given. Fix: resume "
                             f"with the same config (only the number of iterations and the "
                             f"sampling workers may change).")
        run.config_path.write_text(json.dumps(config.to_dict(), indent=2))
        return run

    @property
    def config_path(self) -> Path:
        return self.path / "config.json"

    @property
    def metrics_path(self) -> Path:
        return self.path / "metrics.jsonl"

    @property
    def checkpoint_path(self) -> Path:
        return self.path / "checkpoint.pkl"

    def config(self) -> ExperimentConfig:
        return from_dict(json.loads(self.config_path.read_text()), source=str(self.config_path))

    def log(self, record: dict[str, Any]) -> None:
        """Append one line (one iteration) to metrics.jsonl, flushed at once."""
        with self.metrics_path.open("a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")

    def metrics(self) -> list[dict[str, Any]]:
        if not self.metrics_path.exists():
            return []
        return [json.loads(line) for line in self.metrics_path.read_text().splitlines() if line]

    def save_checkpoint(self, state: Any) -> None:
        """Atomically replace the checkpoint (a crash never leaves half a file)."""
        with replacing(self.checkpoint_path) as partial, partial.open("wb") as f:
            pickle.dump(state, f)

    def load_checkpoint(self) -> Any | None:
        """The state the last completed iteration saved (None: no checkpoint yet)."""
        if not self.checkpoint_path.exists():
            return None
        with self.checkpoint_path.open("rb") as f:
            return _CheckpointUnpickler(f, self.checkpoint_path).load()

    def truncate_metrics(self, iterations: int) -> None:
        """Keep only the first `iterations` lines (those the checkpoint covers)."""
        kept = [r for r in self.metrics() if r["iteration"] < iterations]
        self.metrics_path.write_text("".join(json.dumps(r) + "\n" for r in kept))


#: Classes a checkpoint names that have moved since: (module, name) -> (module, name).
MOVED_CLASSES = {
    ("visuomotor.algorithms.trajectory_only", "TrainingState"):
        ("visuomotor.algorithms.base", "TrainingState"),
    ("visuomotor.algorithms.trajectory_only", "ConditionState"):
        ("visuomotor.algorithms.base", "ConditionState"),
}
#: Classes whose state has changed shape: a checkpoint holding one cannot be resumed.
RETIRED_CLASSES = {("visuomotor.algorithms.badmm_gps", "GPSState")}


class OldCheckpointError(ValueError):
    """A checkpoint written by an older visuomotor whose state no longer fits."""


class _CheckpointUnpickler(pickle.Unpickler):
    """Reads checkpoints of older versions: moved classes by their new names; a retired
    one is a one-line error that says how to go on."""

    def __init__(self, file, path: Path) -> None:
        super().__init__(file)
        self.path = path

    def find_class(self, module: str, name: str):
        if (module, name) in RETIRED_CLASSES:
            raise OldCheckpointError(
                f"{self.path} was written by an older visuomotor ({module}.{name}, since "
                f"split per GPS variant) and cannot be resumed. Fix: rerun without "
                f"--resume, into another --runs-dir or after deleting {self.path.parent}.")
        module, name = MOVED_CLASSES.get((module, name), (module, name))
        return super().find_class(module, name)
