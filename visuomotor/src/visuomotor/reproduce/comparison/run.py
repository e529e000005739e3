"""Running a comparison: every sweep setting on the sweep seeds, each method's best
setting on every seed (serially or on Ray, one core a run), the iLQG line, the report.
Finished runs are skipped and interrupted ones resumed, so the same call continues a
grid."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from visuomotor.config import ExperimentConfig
from visuomotor.reproduce.comparison.report import write_report
from visuomotor.reproduce.comparison.spec import Comparison, final_specs, sweep_specs
from visuomotor.reproduce.ilqg_line import ilqg_reference
from visuomotor.runs import Run

log = logging.getLogger(__name__)

#: One thread per run: the grid's parallelism is across runs (XLA's threads would fight).
SINGLE_THREADED = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false "
                                "intra_op_parallelism_threads=1", "MUJOCO_GL": "egl"}



def _run_one(config: ExperimentConfig, runs_dir: str) -> str:
    """Train `config` to its last iteration (resuming a partial run); the run's path."""
    from visuomotor.train import train  # (imports the learners: only where a run trains)

    run = Run(Path(runs_dir) / config.name)
    done = len(run.metrics()) >= config.algorithm.iterations
    if not done:
        # resume whatever is there: a run stopped before its first checkpoint left only
        # its config.json, and starts again from the beginning (the config must match)
        train(config, runs_dir, resume=run.path.exists(), progress=False, video=False)
    return str(run.path)


class GridError(RuntimeError):
    """Some runs of a grid failed; the others ran to the end."""


def _execute(configs: list[ExperimentConfig], runs_dir: Path, ray: bool, workers: int,
             ray_address: str | None, progress: bool) -> None:
    from tqdm import tqdm

    bar = tqdm(total=len(configs), desc="runs", unit="run", disable=not progress,
               dynamic_ncols=True)
    failed: list[str] = []

    def failure(name: str, error: BaseException) -> None:
        # one failing run does not stop the others: the grid goes on, and says at the end
        log.error("run %s failed: %s", name, error)
        failed.append(f"{name} ({type(error).__name__}: {error})")

    if not ray:
        for config in configs:
            bar.set_postfix_str(config.name)
            try:
                _run_one(config, str(runs_dir))
            except Exception as error:
                failure(config.name, error)
            bar.update(1)
        bar.close()
        _raise_failures(failed, len(configs))
        return
    from visuomotor import compilation_cache
    from visuomotor.sampling.ray_env import import_ray

    ray_module = import_ray()

    started = not ray_module.is_initialized()
    if started:
        ray_module.init(address=ray_address, num_cpus=None if ray_address else workers,
                        include_dashboard=False, log_to_driver=False,
                        runtime_env={"env_vars": {**SINGLE_THREADED,
                                                  **compilation_cache.child_environment()}})
    try:
        remote = ray_module.remote(num_cpus=1, max_retries=1)(_run_one)
        names = {remote.remote(c, str(runs_dir.resolve())): c.name for c in configs}
        pending = list(names)
        while pending:
            finished, pending = ray_module.wait(pending, num_returns=1)
            try:
                ray_module.get(finished)
            except Exception as error:
                failure(names[finished[0]], getattr(error, "cause", None) or error)
            bar.update(1)
    finally:
        bar.close()
        if started:  # its workers hold a simulator and JAX each: give the memory back
            ray_module.shutdown()
    _raise_failures(failed, len(configs))


def _raise_failures(failed: list[str], total: int) -> None:
    if failed:
        raise GridError(f"{len(failed)} of {total} runs failed: " + "; ".join(failed)
                        + ". Fix the cause and run the same command again: finished runs"
                        " are kept, the failed ones resume from their last checkpoint.")


def run_comparisons(comparisons: list[Comparison], out: str | Path, *, ray: bool = False,
                    workers: int = 2, ray_address: str | None = None,
                    progress: bool = True) -> dict[str, Any]:
    """Sweeps, then the best settings on every seed, then the report (module docstring)."""
    out = Path(out)
    runs_dir = out / "runs"
    start = time.perf_counter()
    _execute([s.config for c in comparisons for s in sweep_specs(c)], runs_dir, ray, workers,
             ray_address, progress)
    done = {s.config.name for c in comparisons for s in sweep_specs(c)}
    rest = [s.config for c in comparisons for s in final_specs(c, runs_dir)
            if s.config.name not in done]
    _execute(rest, runs_dir, ray, workers, ray_address, progress)
    references = {c.name: _ilqg_line(c, out) for c in comparisons if c.ilqg_reference}
    seconds = time.perf_counter() - start
    with (out / "invocations.jsonl").open("a", encoding="utf-8") as f:
        # the grid may take several invocations (it resumes): the report sums them
        f.write(json.dumps({"comparisons": [c.name for c in comparisons],
                            "seconds": seconds, "ray": ray, "workers": workers}) + "\n")
    return write_report(comparisons, out, references, seconds)


def _ilqg_line(comparison: Comparison, out: Path) -> dict[str, Any]:
    """iLQG with the true model on the comparison's task (cached in out/)."""
    path = out / f"ilqg_{comparison.name}.json"
    if path.exists():
        return json.loads(path.read_text())
    options = comparison.base.get("task_options", {})
    result = ilqg_reference(comparison.task, iterations=comparison.ilqg_iterations, **options)
    path.write_text(json.dumps(result, indent=2))
    return result
