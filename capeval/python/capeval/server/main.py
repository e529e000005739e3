"""The web application: `create_app(settings)` builds it, `capeval serve` runs it.

    app = create_app(load_settings(database_url="sqlite:///capeval-server.db"))

At start-up it migrates the database (unless told not to), starts the scoring queue
(in-process for SQLite, procrastinate for PostgreSQL) and re-enqueues what a previous
run left unscored. The JSON API lives under /api (OpenAPI at /api/openapi.json, docs at
/api/docs and /api/redoc, their scripts served from /api/docs/assets so that they work
offline); the web pages everywhere else.
"""

from __future__ import annotations

import logging
import time
import uuid
from contextlib import asynccontextmanager
from pathlib import Path

import anyio
from fastapi import APIRouter, FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.responses import JSONResponse
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline
from starlette.exceptions import HTTPException as StarletteHTTPException

from capeval.evaluation import __version__
from capeval.server import crud
from capeval.server.api.routes import admin, campaigns, challenges, health, submissions
from capeval.server.core.config import Settings, load_settings
from capeval.server.core.db import (
    make_engine,
    migrate,
    require_postgres_modules,
    session_factory,
)
from capeval.server.core.logs import configure_logging
from capeval.server.queues import InProcessQueue, ProcrastinateQueue, ScoringQueue
from capeval.server.services.leaderboard_cache import LeaderboardCache
from capeval.server.services.leaderboards import DEFAULT_SORT
from capeval.server.services.scoring import ScoringLimits, check_meteor_resources, check_spice
from capeval.server.services.status_watcher import StatusWatcher
from capeval.server.services.submissions import SubmissionRefused
from capeval.server.web import annotate, pages
from capeval.server.web.deps import SignInFirst, page_error, signin_redirect

log = logging.getLogger("capeval.server")
HERE = Path(__file__).resolve().parent
DOCS_ASSETS = "/api/docs/assets"  # Swagger UI's and ReDoc's scripts, styles and icon


def make_queue(settings: Settings, sessions) -> ScoringQueue:
    limits = ScoringLimits.from_settings(settings)
    if settings.queue_kind == "in-process":
        return InProcessQueue(sessions, limits=limits)
    jobs = ProcrastinateQueue(settings.database_url, limits)
    jobs.ensure_schema()
    return jobs


def create_app(settings: Settings | None = None, *, configure_logs: bool = True) -> FastAPI:
    settings = settings or load_settings()
    if settings.needs_postgres_modules:
        require_postgres_modules()
    if configure_logs:
        configure_logging(settings.log_format, settings.log_level)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        check_meteor_resources()
        check_spice(ScoringLimits.from_settings(settings))
        if settings.migrate:
            migrate(settings.database_url)
        # Requests hold at most database_pool_size sessions at once (api/deps.py:
        # session_slot); the few connections beyond serve the scoring thread.
        engine = make_engine(settings.database_url, pool_size=settings.database_pool_size,
                             max_overflow=2)
        app.state.engine = engine
        app.state.sessions = session_factory(engine)
        app.state.session_slots = anyio.Semaphore(settings.database_pool_size)
        app.state.leaderboards = LeaderboardCache(app.state.sessions)
        app.state.status_watcher = StatusWatcher(app.state.sessions)
        app.state.queue = make_queue(settings, app.state.sessions)
        recovered = app.state.queue.recover()
        log.info("capeval server ready", extra={
            "database": engine.url.render_as_string(hide_password=True),
            "queue": settings.queue_kind, "recovered_jobs": recovered})
        try:
            # One task per process reads what may have changed, for all the requests.
            async with anyio.create_task_group() as watchers:
                watchers.start_soon(app.state.status_watcher.run)
                watchers.start_soon(app.state.leaderboards.run, leaderboards_asked_first)
                try:
                    yield
                finally:
                    # anyio's cancellation, unlike Task.cancel, lets a worker thread's
                    # query end first (at most the start-up warming's few seconds): no
                    # query outlives the engine, or a test's database.
                    watchers.cancel_scope.cancel()
        finally:
            app.state.queue.close()
            engine.dispose()

    # FastAPIOffline is FastAPI with Swagger UI and ReDoc pages whose scripts and styles
    # come from its own package, not a CDN: the docs work on an air-gapped machine.
    app = FastAPIOffline(title="capeval evaluation server", version=__version__,
                         description="Submit COCO caption results, get them scored with "
                                     "BLEU, METEOR, ROUGE-L and CIDEr-D against private "
                                     "references, publish them on leaderboards.",
                         openapi_url="/api/openapi.json", docs_url="/api/docs",
                         redoc_url="/api/redoc", static_url=DOCS_ASSETS,
                         swagger_ui_oauth2_redirect_url="/api/docs/oauth2-redirect",
                         lifespan=lifespan)
    app.state.settings = settings

    api = APIRouter(prefix="/api")
    for module in (health, challenges, submissions, campaigns, admin):
        api.include_router(module.router)
    app.include_router(api)
    app.include_router(pages.router)
    app.include_router(annotate.router)
    app.mount("/static", StaticFiles(directory=HERE / "web" / "static"), name="static")

    @app.exception_handler(SubmissionRefused)
    async def refused(request: Request, error: SubmissionRefused):
        return JSONResponse({"detail": error.problems[0] if len(error.problems) == 1 else
                             f"{len(error.problems)} problems", "problems": error.problems},
                            status_code=error.status)

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException):
        if request.url.path.startswith("/api") or request.url.path.startswith("/static"):
            return await http_exception_handler(request, error)
        return page_error(request, error.status_code, str(error.detail))

    app.add_exception_handler(SignInFirst, signin_redirect)

    app.add_middleware(RequestLog)
    app.add_middleware(BodyLimit, max_bytes=settings.max_upload_bytes + 1024 * 1024)
    return app


def leaderboards_asked_first(session):
    """Each split's leaderboard in its default ranking, JSON and page: what a crowd at a
    deadline reloads (computed at start-up, and again ahead of requests at each change)."""
    for challenge in crud.challenges(session):
        if challenge.splits:
            yield pages.html_leaderboard(challenge.slug, None, None, DEFAULT_SORT, True)
        for split in challenge.splits:
            yield challenges.json_leaderboard(challenge.slug, split.name, None, DEFAULT_SORT,
                                              "desc")
            yield pages.html_leaderboard(challenge.slug, split.name, None, DEFAULT_SORT, True)


class RequestLog:
    """One log line per request (method, path, status, ms, request id, team) and the
    request id on the answer: a plain ASGI middleware, as Starlette's `@app.middleware`
    wrappers cost a task and memory streams a request (a third of a cached leaderboard's
    time in the load bench)."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        given = dict(scope["headers"]).get(b"x-request-id")
        request_id = given.decode("latin-1") if given else uuid.uuid4().hex[:16]
        start = time.perf_counter()
        status = 500

        async def send_with_id(message):
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                message = {**message, "headers": [*message.get("headers", []),
                                                  (b"x-request-id", request_id.encode())]}
            await send(message)

        try:
            await self.app(scope, receive, send_with_id)
        finally:
            if log.isEnabledFor(logging.INFO):
                # request.state is scope["state"]: the principal, when a route set one.
                principal = scope.get("state", {}).get("principal")
                method, path = scope["method"], scope["path"]
                log.info("%s %s %s", method, path, status, extra={
                    "request_id": request_id, "method": method, "path": path,
                    "status": status, "ms": round((time.perf_counter() - start) * 1000, 1),
                    "team": getattr(principal, "team_name", None)})


class BodyLimit:
    """Refuse request bodies over `max_bytes` (413) before they are read into memory or
    spooled to disk: by their Content-Length, or while streaming when there is none."""

    def __init__(self, app, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        length = dict(scope["headers"]).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            return await self._refuse(send)
        seen = 0
        started = False

        async def limited_receive():
            nonlocal seen
            message = await receive()
            seen += len(message.get("body", b""))
            if seen > self.max_bytes:
                raise _TooLarge
            return message

        async def tracking_send(message):
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await self._refuse(send)

    async def _refuse(self, send) -> None:
        response = JSONResponse({"detail": f"the request is larger than the limit of "
                                           f"{self.max_bytes:,} bytes"}, status_code=413)
        await response({"type": "http"}, None, send)


class _TooLarge(Exception):
    pass


def create_app_from_environment() -> FastAPI:
    """The app of one of `capeval serve --workers N`'s processes (settings from the
    CAPEVAL_* environment, which `capeval serve` sets for them)."""
    return create_app(load_settings())
