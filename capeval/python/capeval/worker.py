"""A scoring worker process for the PostgreSQL back-end, the same as `capeval worker`:

    python -m capeval.worker --database-url postgresql+psycopg://.../capeval

Start as many as you like, on any machines that reach the database; they share one
procrastinate queue. Stops on SIGINT/SIGTERM after its running job (or, with
--until-empty, once the queue is empty).
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    from capeval.cli import main as capeval_main

    return capeval_main(["worker", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    raise SystemExit(main())
