"""The `visuomotor` command: train an experiment, plot runs.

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
    train.set_defaults(run=_train)

    plot = verbs.add_parser(
        "plot", help="overlay the learning curves of runs",
        description="Plot distance to target vs samples for runs; runs whose config names "
        "share a prefix before '-seed' are averaged (mean ± std over seeds).")
    plot.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders")
    plot.add_argument("--output", "-o", type=Path, default=Path("learning_curves.png"),
                      help="image file to write (default: learning_curves.png)")
    plot.add_argument("--title", default="", help="plot title")
    plot.set_defaults(run=_plot)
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
    viz.overlay(dict(groups), args.output, title=args.title)
    print(f"wrote {args.output}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
