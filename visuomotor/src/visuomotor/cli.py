"""The `visuomotor` command: train an experiment, compute the iLQG reference, plot runs.

Exit codes: 0 success, 1 the run failed, 2 bad input (config, paths, options).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from visuomotor import __version__

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

EPILOG_TRAIN = """\
examples:
  visuomotor train visuomotor/experiments/peg2d.toml
  visuomotor train visuomotor/experiments/peg2d.toml --seed 1 --iterations 5
  visuomotor train visuomotor/experiments/peg2d.toml --resume

A run writes runs/<name>/: config.json (the resolved config), metrics.jsonl (one line
per iteration), controllers/, checkpoint.pkl, learning_curve.png and a GIF of the final
controllers. --resume continues from the last completed iteration."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="visuomotor",
        description="Guided policy search (Levine et al., JMLR 2016) on JAX and MuJoCo.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"visuomotor {__version__}")
    verbs = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    train = verbs.add_parser(
        "train", help="run an experiment config", epilog=EPILOG_TRAIN,
        description="Learn controllers for an experiment config (TOML).",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    train.add_argument("config", type=Path, help="experiment file, e.g. experiments/peg2d.toml")
    train.add_argument("--seed", type=int, help="random seed (default: the config's)")
    train.add_argument("--iterations", type=int, help="number of iterations (default: config)")
    train.add_argument("--name", help="run name (default: the config's name, plus the seed "
                       "when --seed is given)")
    train.add_argument("--runs-dir", type=Path, default=Path("runs"),
                       help="where run folders go (default: runs/)")
    train.add_argument("--resume", action="store_true", help="continue an existing run")
    train.add_argument("--no-video", dest="video", action="store_false",
                       help="skip the GIF of the final controllers")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.add_argument("--workers", type=int, metavar="N",
                       help="run rollouts on N Ray actors (default: the config's "
                       "[sampling] workers; 0 = in this process); same samples either way")
    train.add_argument("--ray-address", metavar="ADDR",
                       help="an existing Ray cluster, e.g. auto or ray://head:10001 "
                       "(default: start Ray on this machine)")
    train.set_defaults(run=_train)

    plot = verbs.add_parser(
        "plot", help="overlay the learning curves of runs",
        description="Plot distance to target vs samples for runs; runs whose config names "
        "share a prefix before '-seed' are averaged (mean over seeds, shaded from the best to "
        "the worst seed).")
    plot.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders")
    plot.add_argument("--output", "-o", type=Path, default=Path("learning_curves.png"),
                      help="image file to write (default: learning_curves.png)")
    plot.add_argument("--title", default="", help="plot title")
    plot.add_argument("--reference", type=Path, action="append", default=[], metavar="JSON",
                      help="draw the mean final distance of a `visuomotor ilqg` result as a "
                      "dashed line (repeatable)")
    plot.set_defaults(run=_plot)

    ilqg = verbs.add_parser(
        "ilqg", help="the iLQG-with-the-true-model reference line of a task",
        description="Run iLQG on the true MuJoCo model (finite-difference linearisation) "
        "from the controller GPS starts from, on every condition of a task; write the final "
        "distances and costs as JSON (for `visuomotor plot --reference`).",
        epilog="example:\n  visuomotor ilqg peg3d -o runs/ilqg_peg3d.json\n"
        "  visuomotor plot runs/peg3d-seed* --reference runs/ilqg_peg3d.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    ilqg.add_argument("task", help="task name, e.g. peg3d")
    ilqg.add_argument("--iterations", type=int, default=25,
                      help="iLQG iterations per condition (default: 25)")
    ilqg.add_argument("--conditions", type=int, nargs="+", metavar="C",
                      help="condition indices (default: all)")
    ilqg.add_argument("--horizon", type=int, help="shorter horizon T (default: the task's)")
    ilqg.add_argument("--output", "-o", type=Path,
                      help="JSON file to write (default: runs/ilqg_<task>.json)")
    ilqg.add_argument("--quiet", action="store_true", help="no per-iteration log")
    ilqg.set_defaults(run=_ilqg)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.run(args)


def _train(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from visuomotor.config import ConfigError, load_config
    from visuomotor.train import train

    try:
        config = load_config(args.config)
        changes = {}
        if args.seed is not None:
            changes["seed"] = args.seed
            changes["name"] = f"{config.name}-seed{args.seed}"
        if args.name:
            changes["name"] = args.name
        if args.iterations is not None:
            if args.iterations < 1:
                raise ConfigError("--iterations must be at least 1")
            changes["algorithm"] = config.algorithm.__class__(
                **{**vars(config.algorithm), "iterations": args.iterations})
        if args.workers is not None or args.ray_address is not None:
            if args.workers is not None and args.workers < 0:
                raise ConfigError("--workers must be 0 (serial) or more")
            changes["sampling"] = config.sampling.__class__(
                workers=config.sampling.workers if args.workers is None else args.workers,
                ray_address=args.ray_address or config.sampling.ray_address)
        config = config.replace(**changes)
    except ConfigError as error:
        print(f"visuomotor: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        run = train(config, args.runs_dir, resume=args.resume, progress=not args.quiet,
                    video=args.video)
    except (FileExistsError, ValueError, KeyError) as error:
        print(f"visuomotor: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    metrics = run.metrics()[-1]
    print(f"{run.path}: {len(run.metrics())} iterations, "
          f"{metrics['samples_per_condition']} samples per condition, final distances "
          + ", ".join(f"{d:.3f}" for d in metrics["distance"]))
    return EXIT_OK


def _plot(args: argparse.Namespace) -> int:
    from visuomotor import viz
    from visuomotor.runs import Run

    groups: dict[str, list] = defaultdict(list)
    for path in args.runs:
        run = Run(path)
        if not run.metrics_path.exists():
            print(f"visuomotor: error: {path} has no metrics.jsonl. Fix: pass run folders "
                  f"written by `visuomotor train`.", file=sys.stderr)
            return EXIT_BAD_INPUT
        name = json.loads(run.config_path.read_text())["name"]
        groups[name.split("-seed")[0]].append(run.metrics())
    references = {}
    for path in args.reference:
        try:
            result = json.loads(path.read_text())
            label = f"iLQG, true model ({result['task']})"
            references[label] = float(result["mean_final_distance"])
        except (OSError, ValueError, KeyError) as error:
            print(f"visuomotor: error: {path}: not a `visuomotor ilqg` result ({error}). "
                  f"Fix: pass the JSON that `visuomotor ilqg TASK -o FILE` wrote.",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
    viz.overlay(dict(groups), args.output, title=args.title, reference_lines=references)
    print(f"wrote {args.output}")
    return EXIT_OK


def _ilqg(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from visuomotor import envs
    from visuomotor.algorithms.ilqg import ilqg_reference

    if args.task not in envs.names():
        print(f"visuomotor: error: unknown task {args.task!r}. Fix: one of "
              f"{', '.join(envs.names())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    task = envs.make(args.task)
    bad = [c for c in args.conditions or [] if not 0 <= c < task.num_conditions]
    if bad or args.iterations < 1 or (args.horizon is not None and args.horizon < 2):
        print(f"visuomotor: error: conditions must lie in 0..{task.num_conditions - 1}, "
              f"--iterations >= 1, --horizon >= 2", file=sys.stderr)
        return EXIT_BAD_INPUT
    output = args.output or Path("runs") / f"ilqg_{args.task}.json"
    overrides = {} if args.horizon is None else {"horizon": args.horizon}
    result = ilqg_reference(args.task, iterations=args.iterations, conditions=args.conditions,
                            verbose=not args.quiet, **overrides)
    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_suffix(output.suffix + ".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    tmp.replace(output)
    print(f"{output}: final distances "
          + ", ".join(f"{d:.3f}" for d in result["final_distance"])
          + f" (mean {result['mean_final_distance']:.3f})")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
