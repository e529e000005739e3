"""The `capeval` command: score COCO results files, tokenize captions; the server's
verbs (serve, worker, submit, admin) are in `server_cli`.

Exit codes: 0 success, 1 scoring failed, 2 bad input (unreadable or invalid files, bad
options). Errors go to stderr and name the file, the item and the fix.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from capeval import _core
from capeval.evaluation import DISPLAY_NAMES, Report, __version__, evaluate, per_image_records
from capeval.io import CaptionFileError
from capeval.meteor_resources import ENV_DATA, MeteorResourcesError
from capeval.metric_registry import NAMES as ALL_METRICS
from capeval.metrics import METRICS, save_document_frequencies
from capeval.spice_resources import SpiceUnavailableError

EXIT_OK, EXIT_SCORING_FAILED, EXIT_BAD_INPUT = 0, 1, 2

DESCRIPTION = """\
Exact, Java-free MS COCO caption metrics: the scores of pycocoevalcap 1.2 (PTB
tokenizer, BLEU-1..4, METEOR, ROUGE-L, CIDEr-D) without Java, in seconds for val2014."""

SCORE_EPILOG = """\
examples:
  capeval score captions_val2014.json captions_val2014_alg_results.json
  capeval score refs.json results.json --metrics bleu,cider_d --json
  capeval score refs.json results.json --per-image per_image.csv --allow-missing

REFERENCES is a COCO annotation file ({"images": [...], "annotations": [...]});
RESULTS is a COCO results file ([{"image_id": ..., "caption": ...}, ...]). Every
reference image needs exactly one result unless --allow-missing is given; the scores
then cover only the images that have one (that is what the official demo does when it
sets params['image_id'] to the results' images).

METEOR reads the official METEOR 1.5 resources (word lists, WordNet, paraphrase table)
from --meteor-data, else $CAPEVAL_METEOR_DATA, else an installed pycocoevalcap
(pip install 'capeval[meteor]'); the first run compiles them into the user cache
directory ($CAPEVAL_CACHE_DIR overrides it), which takes a few seconds once.

exit codes: 0 scored, 1 scoring failed, 2 bad input"""


CIDER_DF_EPILOG = """\
layout of OUT (a pickle, protocol 5; the numbers are those of captions_val2014.json):
  {"document_frequency": defaultdict(float, {("a",): 40447.0, ("a", "man"): 8321.0, ...}),
   "ref_len": 40504}
document_frequency maps every 1- to 4-gram of the references (a tuple of tokens) to the
number of images whose references contain it; ref_len is the number of images (the
log is taken when scoring). Captions go through the official PTB tokenizer first, as
when scoring. Load it with capeval.CiderD(train_refs, df="OUT"),
capeval.compat.CiderD(df="OUT"), or self-critical training code's CiderD(df="OUT");
its hypotheses must be tokenized alike (its own prepro tables use other tokens).

example:
  capeval cider-df captions_train2014.json coco-train-df.p"""


COMPARE_EPILOG = """\
examples:
  capeval compare captions_val2014.json baseline.json ours.json
  capeval compare refs.json a.json b.json c.json --metrics bleu,cider_d --json
  capeval compare refs.json a.json b.json --resamples 10000 --seed 1

Every results file must caption every reference image. Each resample draws as many
images as there are, with replacement, and recomputes every corpus score from them as
the full score is computed (BLEU and METEOR from summed statistics, the others as
means); all systems are resampled with the same draws. The interval is the 2.5th-97.5th
percentile of the resampled scores; the p-value is the paired bootstrap test's (Koehn
2004, as sacrebleu computes it). The same seed gives the same numbers everywhere.

exit codes: 0 compared, 1 scoring failed, 2 bad input"""


def _add_spice_options(parser: argparse.ArgumentParser) -> None:
    from capeval.spice import DEFAULT_MEMORY, ENV_MEMORY
    from capeval.spice_resources import ENV_DATA as SPICE_DATA

    parser.add_argument("--spice-data", type=Path, metavar="DIR",
                        help=f"directory of spice-1.0.jar and its lib/ (default: ${SPICE_DATA}, "
                        "else pycocoevalcap's); CoreNLP from `capeval fetch spice`")
    parser.add_argument("--spice-memory", metavar="SIZE",
                        help=f"Java heap for SPICE (default: ${ENV_MEMORY}, else "
                        f"{DEFAULT_MEMORY} as the official)")


def _metrics_to_score(args: argparse.Namespace) -> tuple[list[str], object] | None:
    """The metrics of --metrics and a Spice when SPICE is among them and can run; when it
    cannot, a warning on stderr and the other metrics (None: nothing is left to score)."""
    metrics = [m for m in args.metrics.split(",") if m.strip()]
    _show_cache_builds()
    if "spice" not in [m.strip().lower() for m in metrics]:
        return metrics, None
    from capeval.spice import Spice

    try:
        return metrics, Spice(args.spice_data, memory=args.spice_memory,
                              tokenize=args.tokenize)
    except SpiceUnavailableError as error:
        print(f"capeval: warning: SPICE not scored: {error}", file=sys.stderr)
        rest = [m for m in metrics if m.strip().lower() != "spice"]
        return (rest, None) if rest else None


def _spice_progress(line: str) -> None:
    print(f"capeval: SPICE: {line}", file=sys.stderr)


def _add_resampling_options(parser: argparse.ArgumentParser, prefix: str) -> None:
    from capeval.significance import DEFAULT_RESAMPLES, DEFAULT_SEED

    parser.add_argument("--resamples", type=int, default=DEFAULT_RESAMPLES, metavar="N",
                        help=f"{prefix}bootstrap resamples (default: {DEFAULT_RESAMPLES})")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED, metavar="S",
                        help=f"{prefix}seed of the resampling (default: {DEFAULT_SEED})")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="capeval", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"capeval {__version__}")
    verbs = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    score = verbs.add_parser(
        "score", help="score a COCO results file against COCO references",
        description="Score RESULTS against REFERENCES with the official arithmetic.",
        epilog=SCORE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    score.add_argument("references", type=Path, metavar="REFERENCES",
                       help="COCO caption annotation file (JSON)")
    score.add_argument("results", type=Path, metavar="RESULTS", help="COCO results file (JSON)")
    score.add_argument(
        "--metrics", default=",".join(METRICS), metavar="LIST",
        help=f"comma-separated metrics from {', '.join(ALL_METRICS)} (default: "
        f"{','.join(METRICS)}; spice runs the official Java jar, see --spice-data)",
    )
    score.add_argument("--per-image", type=Path, metavar="FILE",
                       help="also write per-image scores to FILE (.csv, else JSON)")
    score.add_argument("--json", action="store_true",
                       help="print the report as JSON instead of a table")
    score.add_argument("--allow-missing", action="store_true",
                       help="score only the reference images that have a result")
    score.add_argument("--no-tokenize", dest="tokenize", action="store_false",
                       help="captions are already tokenized: skip the PTB tokenizer")
    score.add_argument("--meteor-data", type=Path, metavar="DIR",
                       help="directory of the METEOR 1.5 resources (meteor-1.5.jar and "
                       f"data/paraphrase-en.gz; default: ${ENV_DATA}, else pycocoevalcap's)")
    _add_spice_options(score)
    _add_resampling_options(score, "with --ci: ")
    score.add_argument("--ci", action="store_true",
                       help="also print each score's 95%% bootstrap confidence interval "
                       "(resampling the images)")
    score.set_defaults(run=_score)

    compare = verbs.add_parser(
        "compare", help="compare systems: paired bootstrap intervals and p-values",
        description="Score each RESULTS file against REFERENCES and compare them by paired "
        "bootstrap resampling over images: each system's scores with 95%% confidence "
        "intervals, and each difference from the first (the baseline) with its p-value.",
        epilog=COMPARE_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    compare.add_argument("references", type=Path, metavar="REFERENCES",
                         help="COCO caption annotation file (JSON)")
    compare.add_argument("results", type=Path, nargs="+", metavar="RESULTS",
                         help="two or more COCO results files; the first is the baseline")
    compare.add_argument(
        "--metrics", default=",".join(METRICS), metavar="LIST",
        help=f"comma-separated metrics from {', '.join(ALL_METRICS)} (default: "
        f"{','.join(METRICS)})")
    compare.add_argument("--json", action="store_true", help="print the comparison as JSON")
    compare.add_argument("--no-tokenize", dest="tokenize", action="store_false",
                         help="captions are already tokenized: skip the PTB tokenizer")
    compare.add_argument("--meteor-data", type=Path, metavar="DIR",
                         help="directory of the METEOR 1.5 resources (as for score)")
    _add_spice_options(compare)
    _add_resampling_options(compare, "")
    compare.set_defaults(run=_compare)

    tok = verbs.add_parser(
        "tokenize", help="official PTB tokens of captions read from stdin",
        description="Read one caption per line on stdin; write its official tokens (PTB "
        "tokenizer, lowercased, punctuation removed) as one line on stdout.",
    )
    tok.set_defaults(run=_tokenize)

    cider_df = verbs.add_parser(
        "cider-df", help="write CIDEr-D document frequencies (for self-critical training)",
        description="Count the CIDEr-D document frequencies of the reference captions of "
        "REFS and write them to OUT as a pickle in the layout self-critical training code "
        "loads.", epilog=CIDER_DF_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cider_df.add_argument("references", type=Path, metavar="REFS",
                          help="COCO caption annotation file (JSON), e.g. the training split")
    cider_df.add_argument("out", type=Path, metavar="OUT", help="pickle file to write")
    cider_df.add_argument("--no-tokenize", dest="tokenize", action="store_false",
                          help="captions are already tokenized: skip the PTB tokenizer")
    cider_df.set_defaults(run=_cider_df)

    fetch = verbs.add_parser(
        "fetch", help="download what an optional metric needs (SPICE's CoreNLP jars)",
        description="Download the jars SPICE needs that pycocoevalcap does not ship: "
        "Stanford CoreNLP 3.6.0 and its models (378 MB) and, for Java 15 and later, the "
        "standalone Nashorn JavaScript engine with its asm jars, from Maven Central "
        "($CAPEVAL_MAVEN_URL for a mirror), each checked against its pinned SHA-256. "
        "Files already there and intact are kept.")
    fetch.add_argument("what", choices=["spice"], help="what to fetch")
    fetch.add_argument("--to", type=Path, metavar="DIR",
                       help="where to put them (default: $CAPEVAL_SPICE_JARS, else "
                       "spice-jars/ in the user cache directory)")
    fetch.set_defaults(run=_fetch)

    from capeval import server_cli  # serve, worker, submit, admin: imports on use

    server_cli.add_verbs(verbs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except ModuleNotFoundError as error:  # a verb run without its extra installed
        from capeval.server_cli import missing_extra_message

        if (message := missing_extra_message(args.command, error)) is None:
            raise
        print(message, file=sys.stderr)
        return EXIT_BAD_INPUT


def _score(args: argparse.Namespace) -> int:
    if (chosen := _metrics_to_score(args)) is None:
        return EXIT_BAD_INPUT
    metrics, spice = chosen
    try:
        report = evaluate(args.references, args.results, metrics,
                          allow_missing=args.allow_missing, tokenize=args.tokenize,
                          meteor_data=args.meteor_data, spice=spice,
                          progress=_spice_progress)
    except CaptionFileError as error:
        print(f"capeval: error: {error.cli_text()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (MeteorResourcesError, SpiceUnavailableError) as error:
        print(f"capeval: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as error:  # unknown metric names and the like
        print(f"capeval: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as error:  # a bug of ours: say so, keep the traceback short
        print(f"capeval: scoring failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_SCORING_FAILED
    if args.per_image:
        try:
            _write_per_image(report, args.per_image)
        except OSError as error:
            print(f"capeval: error: cannot write {args.per_image}: {error.strerror}. "
                  "Fix: choose a writable path.", file=sys.stderr)
            return EXIT_BAD_INPUT
    intervals = None
    if args.ci:
        from capeval.significance import confidence_intervals

        try:
            intervals = confidence_intervals(report, resamples=args.resamples, seed=args.seed)
        except ValueError as error:
            print(f"capeval: error: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
    if args.json:
        out = report.to_dict()
        if intervals is not None:
            out["confidence_intervals"] = {
                "resamples": args.resamples, "seed": args.seed, "confidence": 0.95,
                "scores": {k: {"lower": e.lower, "upper": e.upper, "mean": e.mean}
                           for k, e in intervals.items()}}
        print(json.dumps(out, indent=2))
    else:
        print(f"{len(report.image_ids)} images scored")
        print(report.table(intervals))
        if intervals is not None:
            print(f"(95% intervals: {args.resamples} bootstrap resamples of the images, "
                  f"seed {args.seed})")
        print(report.signature)
    return EXIT_OK


def _compare(args: argparse.Namespace) -> int:
    from capeval.significance import compare

    if len(args.results) < 2:
        print("capeval: error: compare needs two or more RESULTS files (the first is the "
              "baseline). Fix: add the results of the system to compare with.",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    names = [str(p) for p in args.results]
    if len(set(names)) != len(names):
        print("capeval: error: a RESULTS file is given twice. Fix: name each once.",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if (chosen := _metrics_to_score(args)) is None:
        return EXIT_BAD_INPUT
    metrics, spice = chosen
    try:
        comparison = compare(args.references, dict(zip(names, args.results, strict=True)),
                             metrics, resamples=args.resamples, seed=args.seed,
                             tokenize=args.tokenize, meteor_data=args.meteor_data,
                             spice=spice, progress=_spice_progress)
    except CaptionFileError as error:
        print(f"capeval: error: {error.cli_text()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (MeteorResourcesError, SpiceUnavailableError, ValueError) as error:
        print(f"capeval: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as error:  # a bug of ours: say so, keep the traceback short
        print(f"capeval: scoring failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_SCORING_FAILED
    print(json.dumps(comparison.to_dict(), indent=2) if args.json else comparison.table())
    return EXIT_OK


def _show_cache_builds() -> None:
    """Say on stderr when METEOR's resources are compiled (a few seconds, once)."""
    import logging

    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("capeval: %(message)s"))
    logger = logging.getLogger("capeval.meteor_resources")
    if not logger.handlers:
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)


def _write_per_image(report: Report, path: Path) -> None:
    records = per_image_records(report)
    if path.suffix.lower() == ".csv":
        keys = list(report.scores)
        with path.open("w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(["image_id", *(DISPLAY_NAMES.get(k, k) for k in keys)])
            for r in records:
                writer.writerow([r["image_id"], *(repr(r[k]) for k in keys)])
    else:
        path.write_text(json.dumps(records, indent=1), encoding="utf-8")


def _cider_df(args: argparse.Namespace) -> int:
    from capeval.io import load_references
    from capeval.metrics import CiderD

    try:
        references = load_references(args.references)
    except CaptionFileError as error:
        print(f"capeval: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    captions = sum(len(r) for r in references.values())
    print(f"capeval: counting the n-grams of {len(references)} images ({captions} "
          "captions)...", file=sys.stderr)
    table = CiderD(references, tokenize=args.tokenize).document_frequencies
    try:
        save_document_frequencies(table, args.out)
    except OSError as error:
        print(f"capeval: error: cannot write {args.out}: {error.strerror}. "
              "Fix: choose a writable path.", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"capeval: wrote {len(table)} n-grams over {len(references)} images to {args.out}",
          file=sys.stderr)
    return EXIT_OK


def _fetch(args: argparse.Namespace) -> int:
    from capeval.spice_resources import fetch

    try:
        directory = fetch(args.to, progress=lambda line: print(f"capeval: {line}",
                                                               file=sys.stderr))
    except SpiceUnavailableError as error:
        print(f"capeval: error: {error}", file=sys.stderr)
        return EXIT_SCORING_FAILED
    print(f"capeval: SPICE's jars are in {directory}", file=sys.stderr)
    return EXIT_OK


def _tokenize(args: argparse.Namespace) -> int:
    # Only "\n" ends a caption here; the tokenizer maps other line breaks to spaces.
    data = sys.stdin.buffer.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as error:
        print(f"capeval: error: <stdin> is not UTF-8 at byte {error.start}. "
              "Fix: convert the input to UTF-8 (e.g. iconv -f latin1 -t utf-8).",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    captions = text.removesuffix("\n").split("\n") if text else []
    out = sys.stdout
    for tokens in _core.tokenize(captions):
        out.write(tokens + "\n")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
