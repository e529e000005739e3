"""Load test of the capeval evaluation server: leaderboard readers while teams upload.

    uv run --no-sync python capeval/benches/bench_server_load.py                     # SQLite
    uv run --no-sync python capeval/benches/bench_server_load.py --backend both      # + PostgreSQL
    uv run --no-sync python capeval/benches/bench_server_load.py --readers 5 --submissions 2 \\
        --images 50 --published 2 --requests-per-reader 4                           # a smoke run

First the floor (skip with --no-floor): a minimal FastAPI route returning a constant dict
under uvicorn, in a process of its own, read as phase 4 reads the leaderboard; every
server figure is also printed as a ratio to it, measured in the same run. Then, for each
back-end (the real server, `capeval serve`, as a subprocess; PostgreSQL once per count of
--server-processes):

1. A fresh database (SQLite: a file in a temporary folder; PostgreSQL: a database of its
   own, `capeval_bench`, created and dropped on the server of --postgres-url), migrated;
   a challenge `bench` with one public split val2014 (no submission limits) whose
   reference set c5 is the first --images images of captions_val2014.json with all
   their references; --submissions teams with a token each.
2. `capeval serve --no-demo` on a free port (CAPEVAL_LOG_LEVEL=WARNING), and for
   PostgreSQL --workers `capeval worker` processes (the procrastinate queue); SQLite
   scores on the server's own scoring thread.
3. Seeding (timed, not part of the load figures): the first --published teams upload,
   wait for their scores and publish, so the leaderboard has entries.
4. Phases "JSON readers alone" and "HTML readers alone" (skip with --no-baseline):
   --readers keep-alive connections, each sending its next request as soon as its
   previous answer came (a closed loop that keeps the server saturated, so latency is
   mostly waiting in its queue), to the JSON leaderboard, then to the HTML page. With
   wrk (--readers-client, the default where it is installed) for --wrk-seconds: C, so
   the load generator takes a few percent of the cores the server shares with it; else
   the Python readers of phase 5, --requests-per-reader requests each.
5. Phase "readers + uploads": --readers Python readers (a minimal keep-alive client each,
   every --html-every-th request the HTML page) reading until the last submission is
   scored and published, and, starting at the same moment, every team uploads one
   results file of --images captions (--upload-concurrency at a time), polls GET
   /api/submissions/{id}/status every --poll seconds until it is scored, then publishes
   it (so the leaderboard ends with one entry per team). Measured: latency
   percentiles and requests per second of each kind of request, the time from the
   first upload until every submission is scored, and submissions scored per minute;
   CPU seconds of the server (and workers) and of this process, from /proc.

The captions of a team are the held-out human captions of results_val2014_heldout_human.json,
a team-dependent share (0-50 %) of them replaced by the caption of another image (from
results_val2014_mismatched.json), so that the scores differ. Note that captions_val2014.json
holds all five human captions, the held-out one included, so the scores are high; they do
not matter here.

Every non-2xx answer, connection error, timeout or wrong answer (a leaderboard without the
published entries, a submission that fails) counts as an error; the exit status is 1 when
there is any. The clients, the server, its scoring thread or workers and the database all
share this machine's cores, so the figures are those of one small machine doing everything.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("CAPEVAL_COCO_DATA", REPO.parent / "shared" / "data" / "coco-val2014"))
CAPEVAL = Path(sys.executable).parent / "capeval"
SLUG, SPLIT, BENCH_DB = "bench", "val2014", "capeval_bench"
CLK_TCK = os.sysconf("SC_CLK_TCK")
#: The clients drop an idle connection before uvicorn does (it closes them after 5 s):
#: a request sent on a connection the server is closing fails (RemoteProtocolError),
#: which is the client's race, not the server's fault.
KEEPALIVE_EXPIRY = 4.0
API_PATH = f"/api/challenges/{SLUG}/splits/{SPLIT}/leaderboard"
HTML_PATH = f"/challenges/{SLUG}/leaderboard"


# ---------------------------------------------------------------------------- data

@dataclass
class Data:
    references: dict[int, list[str]]
    uploads: dict[str, list[bytes]]  # "seed" / "load" -> one results file per team


def load_data(data_dir: Path, n_images: int, n_teams: int) -> Data:
    from capeval import io

    dataset = json.loads((data_dir / "captions_val2014.json").read_bytes())
    images = dataset["images"][:n_images]
    if len(images) < n_images:
        raise SystemExit(f"--images {n_images}: the file has only {len(images)} images")
    wanted = {image["id"] for image in images}
    dataset = {"images": images,
               "annotations": [a for a in dataset["annotations"] if a["image_id"] in wanted]}
    references = io.load_references(dataset)
    human = io.load_results(data_dir / "results_val2014_heldout_human.json")
    other = io.load_results(data_dir / "results_val2014_mismatched.json")
    ids = list(references)

    def results(variant: int, variants: int) -> bytes:
        # variant v replaces a share 0.5 * v / variants of the captions, starting at a
        # v-dependent image, by another image's caption.
        replaced = round(len(ids) * 0.5 * variant / max(variants, 1))
        start = (variant * 97) % len(ids)
        swap = {ids[(start + j) % len(ids)] for j in range(replaced)}
        return json.dumps([{"image_id": i, "caption": other[i] if i in swap else human[i]}
                           for i in ids]).encode()

    variants = 2 * n_teams
    return Data(references, {"seed": [results(2 * k, variants) for k in range(n_teams)],
                             "load": [results(2 * k + 1, variants) for k in range(n_teams)]})


# ---------------------------------------------------------------------------- databases

def sqlite_database(folder: Path) -> str:
    return f"sqlite:///{folder / 'server.db'}"


def postgres_admin(url: str):
    import psycopg
    from sqlalchemy import make_url

    conninfo = (make_url(url).set(drivername="postgresql", database="postgres")
                .render_as_string(hide_password=False))
    return psycopg.connect(conninfo, autocommit=True)


def postgres_database(url: str) -> str:
    """A fresh database BENCH_DB on the server of `url` (dropped first if it is there)."""
    from sqlalchemy import make_url

    with postgres_admin(url) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {BENCH_DB} WITH (FORCE)")
        conn.execute(f"CREATE DATABASE {BENCH_DB}")
    return make_url(url).set(database=BENCH_DB).render_as_string(hide_password=False)


def drop_postgres_database(url: str) -> None:
    with postgres_admin(url) as conn:
        conn.execute(f"DROP DATABASE IF EXISTS {BENCH_DB} WITH (FORCE)")


def prepare(url: str, data: Data, n_teams: int) -> list[str]:
    """Migrate, create the challenge, split, reference set and teams; returns the tokens."""
    from capeval.server.core.db import make_engine, migrate, session_factory
    from capeval.server.services import admin
    from capeval.server.services.references import add_reference_set

    migrate(url)
    engine = make_engine(url)
    try:
        with session_factory(engine).begin() as session:
            challenge = admin.create_challenge(session, SLUG, "Load test")
            split = admin.add_split(session, challenge, SPLIT, public=True, daily_limit=None,
                                    total_limit=None)
            add_reference_set(session, split, "c5", data.references)
            return [admin.issue(session, team=admin.create_team(session, f"team-{k:03d}"))
                    for k in range(n_teams)]
    finally:
        engine.dispose()


# ---------------------------------------------------------------------------- processes

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "CAPEVAL_LOG_LEVEL": "WARNING"}
    env.pop("CAPEVAL_SETTINGS_FILE", None)
    with log.open("ab") as out:
        return subprocess.Popen([str(CAPEVAL), *args], stdout=out, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)


def start_script(args: list[str], log: Path) -> subprocess.Popen:
    """This script in a process of its own (the floor app)."""
    with log.open("ab") as out:
        return subprocess.Popen([sys.executable, __file__, *args], stdout=out,
                                stderr=subprocess.STDOUT, start_new_session=True)


def stop(processes: list[subprocess.Popen]) -> None:
    for p in processes:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in processes:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def cpu_seconds(processes: list[subprocess.Popen]) -> float:
    """User + system CPU time so far of the processes and of their live descendants
    (`capeval serve --workers N`'s server processes are children of the one started;
    Linux /proc)."""
    stats: dict[int, list[str]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stats[int(entry.name)] = (entry / "stat").read_text().rpartition(")")[2].split()
            except OSError:
                continue
    children: dict[int, list[int]] = {}
    for pid, fields in stats.items():
        children.setdefault(int(fields[1]), []).append(pid)
    total, todo = 0.0, [p.pid for p in processes]
    while todo:
        pid = todo.pop()
        if pid in stats:
            total += (int(stats[pid][11]) + int(stats[pid][12])) / CLK_TCK
        todo.extend(children.get(pid, []))
    return total


def own_cpu_seconds() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def wait_healthy(base: str, server: subprocess.Popen, log: Path, timeout: float = 90,
                 path: str = "/api/health") -> None:
    import httpx

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise RuntimeError(f"the server exited ({server.returncode}):\n{log.read_text()}")
        try:
            if httpx.get(f"{base}{path}", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise RuntimeError(f"the server did not answer /api/health in {timeout:.0f} s:\n"
                       f"{log.read_text()}")


# ---------------------------------------------------------------------------- load

@dataclass
class Stats:
    latencies: list[float] = field(default_factory=list)
    errors: Counter = field(default_factory=Counter)

    def add(self, seconds: float, error: str | None = None) -> None:
        self.latencies.append(seconds)
        if error:
            self.errors[error] += 1


#: The percentiles every row reports (100: the slowest request).
QUANTILES = (50, 90, 95, 99, 100)


@dataclass
class Summary:
    """What a table row shows: the requests made, their errors and latency percentiles
    (seconds), from the latencies of the Python clients or from wrk's own histogram."""
    n: int
    errors: Counter
    quantiles: dict[int, float]

    @classmethod
    def of(cls, stats: Stats) -> Summary:
        return cls(len(stats.latencies), stats.errors,
                   {q: percentile(stats.latencies, q) for q in QUANTILES})


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0-100)."""
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    rank = max(1, min(len(ordered), round(q / 100 * len(ordered) + 0.5)))
    return ordered[rank - 1]


class RawResponse:
    def __init__(self, status_code: int, content: bytes) -> None:
        self.status_code, self.content = status_code, content

    def json(self):
        return json.loads(self.content)


class RawClient:
    """The least a keep-alive HTTP/1.1 client can do: GET on one connection, read the
    status line, the headers and Content-Length bytes. The readers use it so that the
    load generator, which shares the machine's cores with the server, spends as little
    of them as it can (httpx took about 2.6 ms of CPU a request here, this about a
    tenth; the same client reads the floor and the server, so their ratio is fair)."""

    def __init__(self, base: str) -> None:
        host, _, port = base.removeprefix("http://").partition(":")
        self.host, self.port = host, int(port)
        self.reader = self.writer = None

    async def get(self, path: str) -> RawResponse:
        for attempt in (0, 1):
            if self.writer is None:
                self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
                attempt = 1  # a fresh connection: its failure is the answer
            try:
                self.writer.write(f"GET {path} HTTP/1.1\r\nHost: {self.host}\r\n\r\n".encode())
                head = await self.reader.readuntil(b"\r\n\r\n")
                break
            except (ConnectionError, asyncio.IncompleteReadError):
                await self.aclose()
                if attempt:
                    raise
        lines = head.decode("latin-1").split("\r\n")
        status = int(lines[0].split()[1])
        headers = dict(line.split(": ", 1) for line in lines[1:] if ": " in line)
        length = {k.lower(): v for k, v in headers.items()}.get("content-length")
        if length is None:
            raise ValueError("an answer without Content-Length")
        content = await self.reader.readexactly(int(length))
        if headers.get("connection", "").lower() == "close":
            await self.aclose()
        return RawResponse(status, content)

    async def aclose(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.reader = self.writer = None


async def timed(stats: Stats, request, check=None):
    """Run the request coroutine; record its latency and any error; the response or None."""
    import httpx

    t0 = time.perf_counter()
    try:
        response = await request
    except (httpx.HTTPError, OSError, asyncio.IncompleteReadError, ValueError) as error:
        stats.add(time.perf_counter() - t0, type(error).__name__)
        return None
    seconds = time.perf_counter() - t0
    if not 200 <= response.status_code < 300:
        stats.add(seconds, f"HTTP {response.status_code}")
        return None
    problem = check(response) if check else None
    stats.add(seconds, problem)
    return None if problem else response


def entries_in(content: bytes, html: bool) -> int:
    """How many entries a leaderboard answer shows (counting costs less than parsing):
    each JSON entry has one "team" key, each HTML row a team-NNN name."""
    return content.count(b"team-") if html else content.count(b'"team":')


async def readers(base: str, n_readers: int, n_requests: int | None, html_every: int,
                  min_entries: int,
                  until: asyncio.Event | None = None,
                  api: str = API_PATH) -> tuple[dict[str, Stats], float]:
    """Each reader makes `n_requests` requests, or (n_requests None) requests until
    `until` is set, at least one; returns the statistics and the seconds taken.
    `html_every` -1: the HTML page only."""
    stats = {"leaderboard JSON": Stats(), "leaderboard HTML": Stats()}

    def check_json(response):
        entries = entries_in(response.content, html=False)
        return None if entries >= min_entries else f"{entries} entries"

    def check_html(response):
        return None if entries_in(response.content, html=True) or not min_entries \
            else "no entries"

    # One client (one keep-alive connection) per reader, as separate users would have.
    clients = [RawClient(base) for _ in range(n_readers)]

    async def reader(i: int) -> None:
        client = clients[i]
        j = 0
        while (j < n_requests) if n_requests is not None else (j == 0 or not until.is_set()):
            if html_every < 0 or (html_every and (i + j) % html_every == 0):
                await timed(stats["leaderboard HTML"], client.get(HTML_PATH), check_html)
            else:
                await timed(stats["leaderboard JSON"], client.get(api), check_json)
            j += 1

    try:
        t0 = time.perf_counter()
        await asyncio.gather(*(reader(i) for i in range(n_readers)))
        return stats, time.perf_counter() - t0
    finally:
        await asyncio.gather(*(client.aclose() for client in clients))


#: wrk's summary as one JSON line (latencies in microseconds), printed when it is done.
WRK_REPORT = """
done = function(summary, latency, requests)
  local e = summary.errors
  io.write(string.format('{"requests": %d, "duration_us": %d, "connect": %d, "read": %d, '
    .. '"write": %d, "status": %d, "timeout": %d, "p50": %d, "p90": %d, "p95": %d, '
    .. '"p99": %d, "max": %d}\\n', summary.requests, summary.duration, e.connect, e.read,
    e.write, e.status, e.timeout, latency:percentile(50), latency:percentile(90),
    latency:percentile(95), latency:percentile(99), latency.max))
end
"""


def wrk_phase(base: str, path: str, args, min_entries: int,
              html: bool = False) -> tuple[Summary, float, float]:
    """--readers connections of wrk (one thread: C, a few percent of a core where the
    Python readers took a third) requesting `path` for --wrk-seconds, each as soon as its
    previous answer came; its answers checked before and after by one Python request.
    Returns the summary, the seconds and wrk's CPU seconds."""
    import httpx

    def check() -> str | None:
        found = entries_in(httpx.get(base + path, timeout=60).content, html)
        return None if found >= min_entries else f"{found} entries"

    before_check = check()
    with tempfile.NamedTemporaryFile("w", suffix=".lua") as script:
        script.write(WRK_REPORT)
        script.flush()
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        out = subprocess.run(["wrk", "-t1", f"-c{args.readers}", f"-d{args.wrk_seconds}s",
                              "--timeout", "60s", "-s", script.name, base + path],
                             capture_output=True, text=True, check=False)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    lines = [line for line in out.stdout.splitlines() if line.startswith("{")]
    if out.returncode or not lines:
        raise RuntimeError(f"wrk failed ({out.returncode}):\n{out.stdout}{out.stderr}")
    got = json.loads(lines[-1])
    problems = [p for p in (before_check, check()) if p]
    errors = Counter({kind: got[kind] for kind in ("connect", "read", "write", "timeout")
                      if got[kind]})
    if got["status"]:
        errors["HTTP 4xx/5xx"] = got["status"]
    errors.update(problems)
    quantiles = {q: got[f"p{q}" if q < 100 else "max"] / 1e6 for q in QUANTILES}
    cpu = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return Summary(got["requests"], errors, quantiles), got["duration_us"] / 1e6, cpu


@dataclass
class Outcome:
    upload_done: float | None = None  # seconds after the phase start
    finished: float | None = None
    status: str = "not uploaded"
    created_at: str | None = None
    updated_at: str | None = None


async def submitters(base: str, tokens: list[str], files: list[bytes], concurrency: int,
                     poll: float, timeout: float, publish: bool,
                     t_start: float) -> tuple[dict[str, Stats], list[Outcome]]:
    import httpx

    stats = {"upload (POST submissions)": Stats(), "status poll (GET status)": Stats(),
             "publish (POST publication)": Stats()}
    upload_stats, poll_stats, publish_stats = stats.values()
    outcomes = [Outcome() for _ in tokens]
    gate = asyncio.Semaphore(concurrency)
    limits = httpx.Limits(max_connections=len(tokens) + 1, keepalive_expiry=KEEPALIVE_EXPIRY)
    async with httpx.AsyncClient(base_url=base, limits=limits, timeout=120) as client:
        async def team(k: int) -> None:
            auth = {"Authorization": f"Bearer {tokens[k]}"}
            name = f"captions_{SPLIT}_team{k:03d}_results.json"
            async with gate:
                response = await timed(upload_stats, client.post(
                    f"/api/challenges/{SLUG}/submissions", headers=auth,
                    files={"file": (name, files[k], "application/json")},
                    data={"method_name": f"method {k}"}))
            outcome = outcomes[k]
            if response is None:
                return
            outcome.upload_done = time.perf_counter() - t_start
            sub_id = response.json()["submissions"][0]["id"]
            deadline = time.perf_counter() + timeout
            while True:
                await asyncio.sleep(poll)
                response = await timed(poll_stats, client.get(
                    f"/api/submissions/{sub_id}/status", headers=auth))
                sub = response.json() if response is not None else {"status": "unknown"}
                if sub["status"] in ("scored", "failed"):
                    sub = (await client.get(f"/api/submissions/{sub_id}", headers=auth)).json()
                    break
                if time.perf_counter() > deadline:
                    outcome.status = f"still {sub['status']} after {timeout:.0f} s"
                    return
            outcome.finished = time.perf_counter() - t_start
            outcome.status = sub["status"]
            outcome.created_at, outcome.updated_at = sub["created_at"], sub["updated_at"]
            if sub["status"] == "scored" and publish:
                await timed(publish_stats, client.post(f"/api/submissions/{sub_id}/publication",
                                                       headers=auth))

        await asyncio.gather(*(team(k) for k in range(len(tokens))))
    return stats, outcomes


def final_entries(base: str) -> int:
    import httpx

    response = httpx.get(f"{base}/api/challenges/{SLUG}/splits/{SPLIT}/leaderboard", timeout=60)
    response.raise_for_status()
    return len(response.json()["entries"])


def submission_errors(outcomes: list[Outcome]) -> Counter:
    return Counter(o.status for o in outcomes if o.status != "scored")


# ---------------------------------------------------------------------------- one back-end

@dataclass
class Report:
    backend: str
    rows: list[tuple] = field(default_factory=list)  # (phase, kind, Summary, wall seconds)
    lines: list[str] = field(default_factory=list)
    errors: int = 0


def run_backend(backend: str, args, data: Data, processes_n: int = 1) -> Report:
    report = Report(backend if processes_n == 1 else f"{backend}, {processes_n} server processes")
    folder = Path(tempfile.mkdtemp(prefix="capeval-bench-server-"))
    processes: list[subprocess.Popen] = []
    pg_url = None
    try:
        if backend == "sqlite":
            url = sqlite_database(folder)
        else:
            if not args.postgres_url:
                raise SystemExit("--backend postgresql needs --postgres-url or "
                                 "CAPEVAL_TEST_POSTGRES_URL")
            pg_url = args.postgres_url
            url = postgres_database(pg_url)
        t0 = time.perf_counter()
        tokens = prepare(url, data, args.submissions)
        report.lines.append(f"set-up (migrate, {len(data.references):,} images of "
                            f"references, {len(tokens)} teams): {time.perf_counter() - t0:.1f} s")

        port = free_port()
        base = f"http://127.0.0.1:{port}"
        log = folder / "server.log"
        t0 = time.perf_counter()
        processes.append(start(["serve", "--database-url", url, "--host", "127.0.0.1",
                                "--port", str(port), "--no-demo",
                                "--workers", str(processes_n)], log))
        wait_healthy(base, processes[0], log)
        report.lines.append(f"server start until /api/health answers: "
                            f"{time.perf_counter() - t0:.1f} s")
        if backend == "postgresql":
            for w in range(args.workers):
                processes.append(start(["worker", "--database-url", url],
                                       folder / f"worker{w}.log"))

        # Seeding: published entries for the leaderboard.
        t0 = time.perf_counter()
        stats, outcomes = asyncio.run(submitters(
            base, tokens[:args.published], data.uploads["seed"][:args.published],
            args.upload_concurrency, args.poll, args.scoring_timeout, True, t0))
        seed_errors = sum(sum(s.errors.values()) for s in stats.values())
        seed_errors += sum(submission_errors(outcomes).values())
        report.errors += seed_errors
        report.lines.append(f"seeding: {args.published} submissions uploaded, scored and "
                            f"published in {time.perf_counter() - t0:.1f} s "
                            f"({seed_errors} errors)")

        if args.baseline:
            # Every process serves a publication within a second (leaderboard_cache):
            # the readers-alone phases start once the last one has reached all.
            time.sleep(1.0)
            for phase, html_every in (("JSON readers alone", 0), ("HTML readers alone", -1)):
                cpu0, own0 = cpu_seconds(processes), own_cpu_seconds()
                if args.readers_client == "wrk":
                    kind = "leaderboard HTML" if html_every else "leaderboard JSON"
                    path = HTML_PATH if html_every else API_PATH
                    summary, wall, client_cpu = wrk_phase(base, path, args, args.published,
                                                          html=bool(html_every))
                    report.rows.append((phase, kind, summary, wall))
                else:
                    stats, wall = asyncio.run(readers(base, args.readers,
                                                      args.requests_per_reader, html_every,
                                                      args.published))
                    for kind, st in stats.items():
                        if st.latencies:
                            report.rows.append((phase, kind, Summary.of(st), wall))
                    client_cpu = own_cpu_seconds() - own0
                report.lines.append(f"{phase}: {wall:.1f} s; CPU: server "
                                    f"{cpu_seconds(processes) - cpu0:.1f} s, clients "
                                    f"{client_cpu:.1f} s")

        cpu0, own0 = cpu_seconds(processes), own_cpu_seconds()

        async def both():
            t_start = time.perf_counter()
            done = asyncio.Event()

            async def submit_all():
                try:
                    return await submitters(base, tokens, data.uploads["load"],
                                            args.upload_concurrency, args.poll,
                                            args.scoring_timeout, True, t_start)
                finally:
                    done.set()

            return await asyncio.gather(
                readers(base, args.readers, None, args.html_every, args.published, done),
                submit_all())

        t_phase = time.perf_counter()
        (read_stats, read_wall), (sub_stats, outcomes) = asyncio.run(both())
        phase_wall = time.perf_counter() - t_phase
        for kind, s in read_stats.items():
            report.rows.append(("readers + uploads", kind, Summary.of(s), read_wall))
        for kind, s in sub_stats.items():
            report.rows.append(("readers + uploads", kind, Summary.of(s), phase_wall))
        failed = submission_errors(outcomes)
        report.errors += sum(failed.values())
        scored = [o for o in outcomes if o.status == "scored"]
        uploads_done = max((o.upload_done for o in outcomes if o.upload_done), default=0.0)
        report.lines.append(f"readers + uploads: readers done after {read_wall:.1f} s, the "
                            f"last upload answered after {uploads_done:.1f} s; CPU: server"
                            f"{' and workers' if backend == 'postgresql' else ''} "
                            f"{cpu_seconds(processes) - cpu0:.1f} s, clients "
                            f"{own_cpu_seconds() - own0:.1f} s (of {phase_wall:.1f} s x "
                            f"{os.cpu_count()} cores"
                            f"{'; PostgreSQL itself not counted' if pg_url else ''})")
        if scored:
            from datetime import datetime

            last = max(o.finished for o in scored)
            created = [datetime.fromisoformat(o.created_at) for o in scored]
            updated = [datetime.fromisoformat(o.updated_at) for o in scored]
            window = (max(updated) - min(created)).total_seconds()
            turnaround = [(u - c).total_seconds() for c, u in zip(created, updated, strict=True)]
            report.lines.append(
                f"submissions: {len(scored)} of {len(outcomes)} scored; all scored "
                f"{last:.1f} s after the first upload began (seen by polling every "
                f"{args.poll} s): {len(scored) / last * 60:.0f} scored per minute; by the "
                f"server's clock, first upload received to last scored {window:.1f} s "
                f"({len(scored) / window * 60 if window else float('nan'):.0f} per minute); "
                f"upload received to scored: median {percentile(turnaround, 50):.1f} s, "
                f"max {max(turnaround):.1f} s")
        if failed:
            report.lines.append(f"submissions not scored: {dict(failed)}")
        reads = sum(len(s.latencies) for s in read_stats.values())
        report.lines.append(f"leaderboard requests (JSON and HTML) while uploading: "
                            f"{reads / read_wall:.0f} per second")
        entries = final_entries(base)
        report.lines.append(f"leaderboard at the end: {entries} entries")
        if entries != len(tokens):  # every team has published its scored submission
            report.errors += 1
            report.lines.append(f"error: the leaderboard should have {len(tokens)} entries")
        for _, _, s, _ in report.rows:
            report.errors += sum(s.errors.values())
        for p in processes:
            if p.poll() is not None:
                report.errors += 1
                report.lines.append(f"a server or worker process exited early "
                                    f"({p.returncode}); --keep-logs-on-error keeps its log")
        return report
    finally:
        stop(processes)
        if report.errors and args.keep_logs_on_error:
            print(f"[{backend}] logs kept in {folder}", file=sys.stderr)
        else:
            shutil.rmtree(folder, ignore_errors=True)
        if pg_url:
            drop_postgres_database(pg_url)


# ---------------------------------------------------------------------------- the floor

FLOOR_PATH = "/floor"


def floor_app():
    """The least a FastAPI route can do here: a constant dict, as JSON."""
    from fastapi import FastAPI

    app = FastAPI()
    body = {"challenge": SLUG, "split": SPLIT, "entries": []}

    @app.get(FLOOR_PATH)
    def floor() -> dict:
        return body

    return app


def run_floor(args) -> Report:
    """The same readers against `floor_app` under uvicorn, in a process of its own."""
    report = Report("floor: a minimal FastAPI route returning a constant dict")
    port = free_port()
    folder = Path(tempfile.mkdtemp(prefix="capeval-bench-floor-"))
    process = start_script(["--floor-app", str(port)], folder / "floor.log")
    try:
        wait_healthy(f"http://127.0.0.1:{port}", process, folder / "floor.log",
                     path=FLOOR_PATH)
        base = f"http://127.0.0.1:{port}"
        if args.readers_client == "wrk":
            summary, wall, _ = wrk_phase(base, FLOOR_PATH, args, 0)
        else:
            stats, wall = asyncio.run(readers(base, args.readers, args.requests_per_reader,
                                              0, 0, api=FLOOR_PATH))
            summary = Summary.of(stats["leaderboard JSON"])
        report.rows.append(("floor", "constant dict (JSON)", summary, wall))
        report.errors += sum(summary.errors.values())
        return report
    finally:
        stop([process])
        shutil.rmtree(folder, ignore_errors=True)


def rate_and_p99(report: Report, phase: str, kind: str) -> tuple[float, float] | None:
    for row_phase, row_kind, summary, wall in report.rows:
        if (row_phase, row_kind) == (phase, kind) and summary.n:
            return summary.n / wall, summary.quantiles[99]
    return None


def print_ratios(floor: Report, reports: list[Report]) -> None:
    """Each server's leaderboard against the floor, measured in this run."""
    base = rate_and_p99(floor, "floor", "constant dict (JSON)")
    if base is None:
        return
    print(f"\n### against the floor ({base[0]:.0f} req/s, p99 {base[1] * 1000:.0f} ms)\n")
    print("| server | request | req/s | x floor | p99 ms | p99 x floor |")
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for report in reports:
        for phase, kind in (("JSON readers alone", "leaderboard JSON"),
                            ("HTML readers alone", "leaderboard HTML")):
            got = rate_and_p99(report, phase, kind)
            if got:
                print(f"| {report.backend} | {kind} | {got[0]:.0f} | {got[0] / base[0]:.2f} | "
                      f"{got[1] * 1000:.0f} | {got[1] / base[1]:.2f} |")


# ---------------------------------------------------------------------------- output

def print_report(report: Report) -> None:
    print(f"\n### {report.backend}\n")
    for line in report.lines:
        print(f"- {line}")
    print("\n| phase | request | n | errors | req/s | p50 ms | p90 ms | p95 ms | p99 ms "
          "| max ms |")
    print("| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for phase, kind, s, wall in report.rows:
        errors = sum(s.errors.values())
        cells = [f"{s.quantiles[q] * 1000:.0f}" if s.n else "-" for q in QUANTILES]
        rate = f"{s.n / wall:.0f}" if s.n and wall else "-"
        print(f"| {phase} | {kind} | {s.n:,} | {errors} | {rate} | {' | '.join(cells)} |")
        if s.errors:
            print(f"|  | errors: {dict(s.errors)} | | | | | | | | |")
    print(f"\n{report.backend}: errors: {report.errors}")


class _Help(argparse.RawDescriptionHelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
    def _get_help_string(self, action):
        if action.nargs == 0 or "default" in (action.help or ""):  # flags; said already
            return action.help
        return super()._get_help_string(action)


def parse_args(argv=None):
    parser = argparse.ArgumentParser(
        prog="bench_server_load.py", description=__doc__, formatter_class=_Help,
        epilog="Prints a Markdown table per back-end; exit status 1 when any request "
        "failed or any submission was not scored.")
    parser.add_argument("--backend", choices=("sqlite", "postgresql", "both"), default="sqlite",
                        help="database of the server: SQLite (in-process scoring thread) or "
                        "PostgreSQL (procrastinate queue, --workers worker processes)")
    parser.add_argument("--readers", type=int, default=200,
                        help="concurrent leaderboard readers")
    parser.add_argument("--readers-client", choices=("wrk", "python"),
                        default="wrk" if shutil.which("wrk") else "python",
                        help="the readers of the floor and of the readers-alone phases: wrk "
                        "(apt-get install wrk; a few percent of a core) or Python asyncio "
                        "clients (a third of a core at these rates: the server gets less); "
                        "default: wrk when it is on PATH")
    parser.add_argument("--wrk-seconds", type=int, default=5,
                        help="how long wrk reads in each readers-alone phase")
    parser.add_argument("--requests-per-reader", type=int, default=25,
                        help="Python readers: leaderboard requests each reader makes in the "
                        "readers-alone phases, one after another")
    parser.add_argument("--html-every", type=int, default=5,
                        help="every N-th request of a reader is the HTML page (0: JSON only)")
    parser.add_argument("--submissions", type=int, default=50,
                        help="teams, each uploading one submission in the load phase")
    parser.add_argument("--images", type=int, default=5000,
                        help="images of the split (first of captions_val2014.json) and "
                        "captions per submission")
    parser.add_argument("--published", type=int, default=20,
                        help="submissions scored and published before the measurements")
    parser.add_argument("--upload-concurrency", type=int, default=10,
                        help="uploads in flight at once")
    parser.add_argument("--poll", type=float, default=0.5,
                        help="seconds between status polls of a submission")
    parser.add_argument("--scoring-timeout", type=float, default=300,
                        help="seconds a submission may take to be scored before it counts "
                        "as an error")
    parser.add_argument("--workers", type=int, default=2,
                        help="capeval worker processes (PostgreSQL only)")
    parser.add_argument("--server-processes", default="1,2",
                        help="PostgreSQL only: run once per count of server processes "
                        "(capeval serve --workers N), comma-separated")
    parser.add_argument("--no-floor", dest="floor", action="store_false",
                        help="skip the floor (a minimal FastAPI route, measured first)")
    parser.add_argument("--floor-app", type=int, metavar="PORT", help=argparse.SUPPRESS)
    parser.add_argument("--postgres-url", default=os.environ.get("CAPEVAL_TEST_POSTGRES_URL"),
                        help="a PostgreSQL server to use (its database is not touched: the "
                        f"bench creates and drops {BENCH_DB} beside it; default: "
                        "$CAPEVAL_TEST_POSTGRES_URL)")
    parser.add_argument("--data", type=Path, default=DATA,
                        help="folder of the COCO val2014 files (default: $CAPEVAL_COCO_DATA "
                        "or shared/data/coco-val2014, here %(default)s)")
    parser.add_argument("--no-baseline", dest="baseline", action="store_false",
                        help="skip the readers-alone phase")
    parser.add_argument("--keep-logs-on-error", action="store_true",
                        help="keep the temporary folder with the server logs after errors")
    args = parser.parse_args(argv)
    args.published = min(args.published, args.submissions)
    try:
        args.server_processes = [int(n) for n in str(args.server_processes).split(",")]
    except ValueError:
        parser.error("--server-processes: comma-separated counts, e.g. 1,2")
    for name in ("readers", "requests_per_reader", "wrk_seconds", "submissions", "images",
                 "upload_concurrency", "workers"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be at least 1")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.floor_app:
        import uvicorn

        uvicorn.run(floor_app(), host="127.0.0.1", port=args.floor_app, log_level="warning",
                    access_log=False)
        return 0
    if not (args.data / "captions_val2014.json").is_file():
        print(f"no COCO val2014 data in {args.data} (set CAPEVAL_COCO_DATA or --data)",
              file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    data = load_data(args.data, args.images, args.submissions)
    print(f"capeval server load test ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, {time.strftime('%Y-%m-%d')}): {args.readers} readers "
          f"(alone: {args.requests_per_reader} requests each; with the uploads: until the "
          f"last is published; every {args.html_every or 'no'}-th request the HTML page), "
          f"{args.submissions} submissions of {args.images:,} captions, "
          f"{args.upload_concurrency} uploads at a time, {args.published} published first; "
          f"data loaded in {time.perf_counter() - t0:.1f} s", flush=True)
    backends = ("sqlite", "postgresql") if args.backend == "both" else (args.backend,)
    total = 0
    floor = run_floor(args) if args.floor else None
    if floor is not None:
        print_report(floor)
        total += floor.errors
    reports = []
    for backend in backends:
        for n in (args.server_processes if backend == "postgresql" else [1]):
            report = run_backend(backend, args, data, n)
            print_report(report)
            reports.append(report)
            total += report.errors
    if floor is not None:
        print_ratios(floor, reports)
    print(f"\ntotal errors: {total}; whole run {time.perf_counter() - t0:.1f} s")
    return 1 if total else 0


if __name__ == "__main__":
    sys.exit(main())
