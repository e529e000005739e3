"""A scoring worker process for the PostgreSQL back-end:

    python -m capeval.server.worker --database-url postgresql+psycopg://.../capeval

Start as many as you like, on any machines that reach the database; they share one
procrastinate queue. Stops on SIGINT/SIGTERM after its running job (or, with
--until-empty, once the queue is empty).
"""

from __future__ import annotations

import argparse
import logging
import os

from capeval.server.queues import ProcrastinateQueue


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m capeval.server.worker",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--database-url", default=os.environ.get("CAPEVAL_DATABASE_URL"),
                        help="the server's PostgreSQL URL (default: $CAPEVAL_DATABASE_URL)")
    parser.add_argument("--concurrency", type=int, default=1,
                        help="jobs run at once by this process (default: 1)")
    parser.add_argument("--until-empty", action="store_true",
                        help="exit once no job is waiting (for batch runs and tests)")
    args = parser.parse_args(argv)
    if not args.database_url:
        parser.error("give --database-url or set CAPEVAL_DATABASE_URL")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    jobs = ProcrastinateQueue(args.database_url)
    jobs.ensure_schema()
    jobs.run_worker(wait=not args.until_empty, concurrency=args.concurrency)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
