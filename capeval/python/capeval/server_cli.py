"""The server's verbs of the `capeval` command: serve, worker, admin, submit.

Kept apart from `cli.py` so that `capeval score` needs none of the server's
dependencies; each verb imports what it needs when it runs, and a dependency missing
there is reported as the extra to install (`missing_extra_message`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from capeval.server import campaign_commands

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

#: The extra that brings what each verb imports (`capeval[postgres]` includes the server).
VERB_EXTRAS = {"serve": "server", "admin": "server", "worker": "postgres", "submit": "client"}
#: Modules only the PostgreSQL back-end imports, whichever verb it is.
POSTGRES_ONLY = {"psycopg", "psycopg_binary", "psycopg_c", "psycopg_pool", "procrastinate"}

SERVE_EPILOG = """\
examples:
  capeval serve                                  # SQLite file ./capeval-server.db, demo challenge
  capeval serve --port 9000 --no-demo
  CAPEVAL_DATABASE_URL=postgresql+psycopg://capeval@db/capeval capeval serve --host 0.0.0.0
      (then start scoring workers anywhere: capeval worker; PostgreSQL needs the
      postgres extra: pip install 'capeval[postgres]')
  CAPEVAL_DATABASE_URL=postgresql+psycopg://... capeval serve --workers 4   # 4 processes

settings: CAPEVAL_DATABASE_URL, CAPEVAL_QUEUE (auto | in-process | procrastinate),
CAPEVAL_MAX_UPLOAD_BYTES, CAPEVAL_MAX_CAPTION_CHARS (2000), CAPEVAL_SCORING_MEMORY_BYTES
(8 GiB a job), CAPEVAL_SCORING_TIMEOUT_SECONDS (3600), CAPEVAL_SCORING_MAX_ATTEMPTS (3),
CAPEVAL_LOG_FORMAT (json | text), CAPEVAL_LOG_LEVEL, CAPEVAL_SECURE_COOKIES, CAPEVAL_SPICE
(off | on), CAPEVAL_SPICE_MEMORY, or the same names in a TOML file (--settings or
CAPEVAL_SETTINGS_FILE)."""

ADMIN_EPILOG = """\
examples:
  capeval admin challenge create coco --title "COCO Captions"
  capeval admin split add coco val2014 --public --daily-limit none --total-limit none
  capeval admin split add coco test2014 --daily-limit 1 --total-limit 5
  capeval admin references load coco test2014 c5 captions_test2014_c5.json
  capeval admin team create "Show and Tell" --member "Ada <ada@example.org>"
  capeval admin token issue --team "Show and Tell"
  capeval admin rescore coco                     # after a metric upgrade"""


def add_verbs(verbs: argparse._SubParsersAction) -> None:
    raw = argparse.RawDescriptionHelpFormatter

    serve = verbs.add_parser("serve", help="run the evaluation server (web pages and API)",
                             description="Run the evaluation server. On an empty database "
                             "it creates a demo challenge and prints a team token.",
                             epilog=SERVE_EPILOG, formatter_class=raw)
    _database_option(serve)
    serve.add_argument("--host", default="127.0.0.1", help="address to listen on "
                       "(default: 127.0.0.1, this machine only)")
    serve.add_argument("--port", type=int, default=8000, help="port (default: 8000)")
    serve.add_argument("--no-demo", dest="demo", action="store_false",
                       help="do not create the demo challenge on an empty database")
    serve.add_argument("--workers", type=int, default=1, metavar="N",
                       help="server processes on the one port (uvicorn's workers; default "
                       "1). More than one needs PostgreSQL and its queue: scoring then "
                       "runs in `capeval worker` processes")
    serve.set_defaults(run=_serve)

    worker = verbs.add_parser("worker", help="run a scoring worker (PostgreSQL servers)",
                              description="Score queued submissions of a PostgreSQL server; "
                              "run any number, on any machines that reach the database.")
    _database_option(worker)
    worker.add_argument("--concurrency", type=int, default=1,
                        help="jobs this process runs at once (default: 1)")
    worker.add_argument("--until-empty", action="store_true",
                        help="exit once no job is waiting")
    worker.add_argument("--stalled-after", type=float, default=30.0, metavar="SECONDS",
                        help="hand a job to another worker when its worker has sent no "
                        "heartbeat for this long (killed, machine lost; default: 30)")
    worker.set_defaults(run=_worker)

    submit = verbs.add_parser(
        "submit", help="upload results to an evaluation server",
        description="Upload a COCO results file (or a zip of one per split) to a server, "
        "optionally wait for its scores and publish them.",
        epilog="the token comes from --token or $CAPEVAL_TOKEN.\n\nexamples:\n"
        "  capeval submit --challenge coco-demo captions_val2014_fakecap_results.json --wait\n"
        "  capeval submit --server https://eval.example.org --challenge coco results.zip",
        formatter_class=raw)
    submit.add_argument("file", type=Path, help="results JSON or zip")
    submit.add_argument("--server", default=os.environ.get("CAPEVAL_SERVER",
                                                           "http://127.0.0.1:8000"),
                        help="server URL (default: $CAPEVAL_SERVER or http://127.0.0.1:8000)")
    submit.add_argument("--token", default=os.environ.get("CAPEVAL_TOKEN"),
                        help="the team's API token (default: $CAPEVAL_TOKEN)")
    submit.add_argument("--challenge", required=True, help="challenge slug, e.g. coco-demo")
    submit.add_argument("--split", help="split of a JSON whose name does not say it")
    submit.add_argument("--method-name", default="", help="shown on the leaderboard")
    submit.add_argument("--description", default="")
    submit.add_argument("--paper-url")
    submit.add_argument("--wait", action="store_true", help="wait for the scores")
    submit.add_argument("--publish", action="store_true",
                        help="publish on the leaderboard once scored (implies --wait)")
    submit.set_defaults(run=_submit)

    admin = verbs.add_parser("admin", help="manage challenges, splits, teams, tokens",
                             description="Organisers' commands, run on the database directly.",
                             epilog=ADMIN_EPILOG, formatter_class=raw)
    _database_option(admin)
    things = admin.add_subparsers(dest="thing", required=True, metavar="WHAT")

    challenge = things.add_parser("challenge", help="create or list challenges")
    cverbs = challenge.add_subparsers(dest="action", required=True)
    create = cverbs.add_parser("create", help="create a challenge")
    create.add_argument("slug", help="short name in URLs, e.g. coco")
    create.add_argument("--title", required=True)
    create.add_argument("--description", default="")
    cverbs.add_parser("list", help="list challenges, splits and reference sets")

    split = things.add_parser("split", help="add a split to a challenge")
    split_add = split.add_subparsers(dest="action", required=True).add_parser("add")
    split_add.add_argument("challenge")
    split_add.add_argument("name", help="as COCO names its files: val2014, test2014, ...")
    split_add.add_argument("--public", action="store_true",
                           help="return per-image scores (default: private, corpus only)")
    split_add.add_argument("--daily-limit", type=_limit, default=1,
                           help="submissions per team per UTC day, or none (default: 1)")
    split_add.add_argument("--total-limit", type=_limit, default=5,
                           help="submissions per team in total, or none (default: 5)")

    refs = things.add_parser("references", help="load a reference set into a split")
    refs_load = refs.add_subparsers(dest="action", required=True).add_parser("load")
    refs_load.add_argument("challenge")
    refs_load.add_argument("split")
    refs_load.add_argument("name", help="e.g. c5 or c40")
    refs_load.add_argument("file", type=Path, help="COCO caption annotation file")

    team = things.add_parser("team", help="create a team")
    team_create = team.add_subparsers(dest="action", required=True).add_parser("create")
    team_create.add_argument("name")
    team_create.add_argument("--member", action="append", default=[], metavar="'NAME <EMAIL>'")

    token = things.add_parser("token", help="issue or revoke API tokens")
    tverbs = token.add_subparsers(dest="action", required=True)
    issue = tverbs.add_parser("issue", help="issue a token (printed once)")
    who = issue.add_mutually_exclusive_group(required=True)
    who.add_argument("--team")
    who.add_argument("--admin", action="store_true")
    issue.add_argument("--label", default="")
    revoke = tverbs.add_parser("revoke", help="revoke tokens by their prefix")
    revoke.add_argument("prefix", help="the first 10 characters, e.g. cpe_AbC123")

    campaign_commands.add_parsers(things)

    rescore = things.add_parser("rescore", help="score every finished submission again")
    rescore.add_argument("challenge")
    rescore.add_argument("--split")
    admin.set_defaults(run=_admin)


def _database_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--database-url", help="SQLAlchemy URL (default: "
                        "$CAPEVAL_DATABASE_URL or sqlite:///capeval-server.db)")
    parser.add_argument("--settings", type=Path, help="TOML settings file")


def _limit(text: str) -> int | None:
    if text.lower() in ("none", "unlimited"):
        return None
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give a number or none") from None
    if value < 1:
        raise argparse.ArgumentTypeError("a limit is at least 1 (or none)")
    return value


def missing_extra_message(verb: str, error: ModuleNotFoundError) -> str | None:
    """The one line to print when `verb` failed to import a dependency that an extra
    brings, or None when the missing module is no extra's (ours, or Python's own)."""
    module = (error.name or "").partition(".")[0]
    if (verb not in VERB_EXTRAS or not module or module == "capeval"
            or module in sys.stdlib_module_names):
        return None
    extra = "postgres" if module in POSTGRES_ONLY else VERB_EXTRAS[verb]
    return (f"capeval {verb}: needs the {extra} extra ({module} is not installed); "
            f"pip install 'capeval[{extra}]'")


def _settings(args: argparse.Namespace, **overrides):
    from pydantic import ValidationError

    from capeval.server.core.config import load_settings

    if args.database_url:
        overrides["database_url"] = args.database_url
    try:
        settings = load_settings(args.settings, **overrides)
    except FileNotFoundError as error:
        raise SystemExit(_error(str(error))) from None
    except ValidationError as error:
        problems = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}"
                             for e in error.errors())
        source = args.settings or "the CAPEVAL_* environment variables"
        raise SystemExit(_error(f"bad settings in {source}: {problems}")) from None
    if settings.needs_postgres_modules:
        from capeval.server.core.db import require_postgres_modules

        require_postgres_modules()  # before anything half-starts without them
    return settings


def _error(message: str) -> int:
    print(f"capeval: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from capeval.server.core.db import make_engine, migrate, session_factory
    from capeval.server.demo import SLUG, create_demo
    from capeval.server.main import create_app

    settings = _settings(args)
    if args.workers < 1:
        return _error(f"--workers {args.workers}: give 1 or more server processes")
    if args.workers > 1 and settings.queue_kind == "in-process":
        return _error(
            f"--workers {args.workers} needs the procrastinate queue: the in-process queue "
            "scores in the process that took the upload, and SQLite takes one writer at a "
            "time. Fix: use PostgreSQL (CAPEVAL_DATABASE_URL=postgresql+psycopg://...; "
            "scoring in `capeval worker` processes), or serve with one process")
    if (problem := _meteor_problem() or _spice_problem(settings)) is not None:
        return _error(problem)
    migrate(settings.database_url)
    url = f"http://{args.host}:{args.port}"
    if args.demo:
        engine = make_engine(settings.database_url)
        samples = (Path(settings.database_url.removeprefix("sqlite:///")).resolve().parent
                   if settings.backend == "sqlite" else Path.cwd()) / "capeval-demo-results"
        demo = create_demo(session_factory(engine), samples)
        engine.dispose()
        if demo is not None:
            print(f"Created the demo challenge {SLUG}.\n"
                  f"  team 'demo' token (shown once): {demo.team_token}\n"
                  f"  admin token (shown once):       {demo.admin_token}\n"
                  f"  sample submissions: {demo.samples[0].parent}/\n"
                  f"  try: CAPEVAL_TOKEN={demo.team_token} capeval submit --server {url} "
                  f"--challenge {SLUG} {demo.samples[0]} --wait", flush=True)
        else:
            print("A new token for a team: capeval admin token issue --team NAME "
                  "(the demo team is 'demo')", flush=True)
    print(f"capeval server on {url}  (API docs: {url}/api/docs; Ctrl-C stops)", flush=True)
    if args.workers == 1:
        uvicorn.run(create_app(settings.model_copy(update={"migrate": False})),
                    host=args.host, port=args.port, log_config=None, access_log=False)
        return EXIT_OK
    # uvicorn starts each process from an import string; they read their settings from
    # the environment, which carries what this command was given.
    os.environ.update({"CAPEVAL_DATABASE_URL": settings.database_url, "CAPEVAL_MIGRATE": "false"})
    if args.settings:
        os.environ["CAPEVAL_SETTINGS_FILE"] = str(Path(args.settings).resolve())
    uvicorn.run("capeval.server.main:create_app_from_environment", factory=True,
                workers=args.workers, host=args.host, port=args.port, log_config=None,
                access_log=False)
    return EXIT_OK


def _spice_problem(settings) -> str | None:
    """Why SPICE, switched on, cannot score here, or None."""
    from capeval.server.services.scoring import ScoringLimits, check_spice
    from capeval.spice_resources import SpiceUnavailableError

    try:
        check_spice(ScoringLimits.from_settings(settings))
    except SpiceUnavailableError as error:
        return f"CAPEVAL_SPICE=on, but {error}"
    return None


def _meteor_problem() -> str | None:
    """Why METEOR cannot score here (its resources are missing), or None."""
    from capeval.meteor_resources import MeteorResourcesError
    from capeval.server.services.scoring import check_meteor_resources

    try:
        check_meteor_resources()
    except MeteorResourcesError as error:
        return f"the server scores METEOR, but {error}"
    return None


def _worker(args: argparse.Namespace) -> int:
    import logging

    from capeval.server.core.logs import configure_logging
    from capeval.server.queues import ProcrastinateQueue
    from capeval.server.services.scoring import ScoringLimits

    settings = _settings(args)
    if settings.backend != "postgresql":
        return _error(f"{settings.database_url}: workers need PostgreSQL; a SQLite server "
                      f"scores in its own process (capeval serve), no worker needed")
    if (problem := _meteor_problem() or _spice_problem(settings)) is not None:
        return _error(problem)
    configure_logging(settings.log_format, settings.log_level)
    logging.getLogger("capeval").info("scoring worker started")
    jobs = ProcrastinateQueue(settings.database_url, ScoringLimits.from_settings(settings))
    jobs.ensure_schema()
    jobs.run_worker(wait=not args.until_empty, concurrency=args.concurrency,
                    stalled_after=args.stalled_after)
    return EXIT_OK


def _submit(args: argparse.Namespace) -> int:
    import httpx  # noqa: F401  (capeval[client]: imported here so a missing one is named)

    from capeval.client import Client, ServerError

    if not args.token:
        return _error("no token: give --token or set CAPEVAL_TOKEN (the organisers issue "
                      "tokens; `capeval serve` prints the demo team's)")
    if not args.file.is_file():
        return _error(f"{args.file}: no such file")
    with Client(args.server, args.token) as client:
        try:
            subs = client.submit(args.challenge, args.file, split=args.split,
                                 method_name=args.method_name, description=args.description,
                                 paper_url=args.paper_url)
            for sub in subs:
                print(f"submission {sub['id']}: {sub['split']} {sub['status']}")
            if not (args.wait or args.publish):
                return EXIT_OK
            status = EXIT_OK
            for sub in subs:
                sub = client.wait(sub["id"])
                _print_submission(sub)
                if sub["status"] == "failed":
                    status = EXIT_FAILED
                elif args.publish:
                    client.publish(sub["id"])
                    print(f"submission {sub['id']} published on the {sub['split']} leaderboard")
            return status
        except ServerError as error:
            print(f"capeval: {error}", file=sys.stderr)
            for problem in error.problems:
                print(f"  {problem}", file=sys.stderr)
            return EXIT_BAD_INPUT


def _print_submission(sub: dict) -> None:
    from capeval.evaluation import DISPLAY_NAMES

    print(f"submission {sub['id']} ({sub['split']}): {sub['status']}")
    if sub["reason"]:
        print(f"  {sub['reason']}")
    for score in sub["scores"]:
        print(f"  against {score['reference_set']}:")
        for key, value in score["corpus"].items():
            print(f"    {DISPLAY_NAMES.get(key, key):<8} {value:.4f}")


def _admin(args: argparse.Namespace) -> int:
    from capeval import io
    from capeval.server.core.db import make_engine, migrate, session_factory
    from capeval.server.services import admin

    settings = _settings(args)
    migrate(settings.database_url)
    engine = make_engine(settings.database_url)
    sessions = session_factory(engine)
    try:
        with sessions.begin() as session:
            message = _admin_action(args, session, admin)
        if args.thing == "rescore" and message[1]:
            _enqueue(settings, message[1])
        print(message[0])
        return EXIT_OK
    except (admin.AdminError, io.CaptionFileError, ValueError) as error:
        return _error(str(error))
    finally:
        engine.dispose()


def _admin_action(args, session, admin) -> tuple[str, list[int]]:
    thing, action = args.thing, getattr(args, "action", None)
    if thing == "challenge" and action == "create":
        admin.create_challenge(session, args.slug, args.title, args.description)
        return f"created challenge {args.slug}", []
    if thing == "challenge":
        from sqlalchemy import select

        from capeval.server.models import Challenge

        lines = []
        for c in session.scalars(select(Challenge).order_by(Challenge.id)):
            lines.append(f"{c.slug}: {c.title}")
            for s in c.splits:
                sets = ", ".join(f"{rs.name} ({rs.num_images:,} images, up to "
                                 f"{rs.refs_per_image} refs)"
                                 for rs in s.reference_sets) or "no reference set"
                lines.append(f"  {s.name} ({'public' if s.public else 'private'}; limits "
                             f"{s.daily_limit or 'none'}/day, {s.total_limit or 'none'} in "
                             f"total): {sets}")
        return "\n".join(lines) or "no challenges", []
    if thing == "split":
        challenge = admin.get_challenge(session, args.challenge)
        admin.add_split(session, challenge, args.name, public=args.public,
                        daily_limit=args.daily_limit, total_limit=args.total_limit)
        return f"added split {args.name} to {args.challenge}", []
    if thing == "references":
        challenge = admin.get_challenge(session, args.challenge)
        split = admin.get_split(session, challenge, args.split)
        rs = admin.load_reference_set(session, split, args.name, args.file)
        return (f"loaded {args.name} into {args.challenge}/{args.split}: {rs.num_images:,} "
                f"images, up to {rs.refs_per_image} references each"), []
    if thing == "team":
        members = [_member(text) for text in args.member]
        admin.create_team(session, args.name, members)
        return f"created team {args.name}", []
    if thing == "token" and action == "issue":
        team = None if args.admin else admin.get_team(session, args.team)
        token = admin.issue(session, team=team, admin=args.admin, label=args.label)
        return token, []
    if thing == "campaign":
        return campaign_commands.run(args, session), []
    if thing == "token":
        n = admin.revoke(session, args.prefix)
        if not n:
            raise admin.AdminError(f"no live token starts with {args.prefix!r}")
        return f"revoked {n} token{'s' if n != 1 else ''}", []
    challenge = admin.get_challenge(session, args.challenge)
    split = admin.get_split(session, challenge, args.split) if args.split else None
    ids = admin.requeue_for_rescoring(session, challenge, split)
    return f"queued {len(ids)} submissions for rescoring", ids


def _member(text: str) -> tuple[str, str]:
    name, _, rest = text.partition("<")
    email = rest.rstrip(">").strip()
    if not email or "@" not in email:
        raise ValueError(f"member {text!r}: write it as 'Name <email@example.org>'")
    return name.strip(), email


def _enqueue(settings, ids: list[int]) -> None:
    """Rescoring jobs: procrastinate gets them now; an in-process server finds them
    itself within seconds (it looks for queued submissions when idle)."""
    if settings.queue_kind == "procrastinate":
        from capeval.server.queues import ProcrastinateQueue

        jobs = ProcrastinateQueue(settings.database_url)
        jobs.ensure_schema()
        try:
            for submission_id in ids:
                jobs.enqueue(submission_id)
        finally:
            jobs.close()
