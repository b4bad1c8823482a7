"""The HTTP API and the map page: ``create_app(db_path=...)`` builds the FastAPI app.

A thin layer: missions are read by ``sprayplan.io`` with ``sprayplan.options``, plans come
from ``sprayplan.solve`` run in solver processes (jobs.py), every stored plan has passed
``sprayplan.validate``, summaries come from ``sprayplan.report``, and everything is kept in
SQLite (store.py). The routes live in one module per area (``ROUTERS``), each built from
the app's ``WebState``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from .. import __version__
from ..errors import InfeasibleError, InputError
from . import backgrounds, info, missions, pages, plans
from .jobs import Runner
from .limits import BodyLimit, JsonDepthLimit, Limits
from .live import router as live_router
from .schemas import ApiError, error_response, field_name, responses
from .security import Guard, HostCheck, SecurityHeaders, Tokens
from .state import WebState
from .store import Store

log = logging.getLogger("sprayplan")

# the API's routers, by area, each ``router(WebState) -> APIRouter`` (mounted under /api)
ROUTERS = (info, missions, backgrounds, plans)


def default_db_path() -> Path:
    """``$XDG_DATA_HOME/sprayplan/sprayplan.db`` (``~/.local/share/...`` by default)."""
    root = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(root) / "sprayplan" / "sprayplan.db"


def default_workers() -> int:
    """One solver process per core, leaving one core to the server (at least one)."""
    return max(1, (os.cpu_count() or 2) - 1)


def create_app(
    db_path: str | os.PathLike[str] | None = None,
    *,
    workers: int | None = None,
    limits: Limits | None = None,
    allowed_hosts: list[str] | None = None,
    token: str | None = None,
) -> FastAPI:
    """The web app over the SQLite database at ``db_path`` (created if missing).

    Jobs left queued or running by a previous server on this database are marked failed:
    one server per database file. ``allowed_hosts`` restricts the Host header to these
    names and the loopback ones (the serve command passes ``[]`` when it binds to a
    loopback address, against DNS rebinding); None accepts any Host. With ``token`` every
    request needs it, as ``Authorization: Bearer TOKEN`` or the cookie set by a one-time
    link ``/login/CODE`` (``app.state.tokens.new_code()``). Every request that changes data
    needs the header ``X-Sprayplan`` and, from a browser, this server's own origin.
    """
    lim = limits or Limits()
    store = Store(default_db_path() if db_path is None else db_path)
    interrupted = store.fail_interrupted_jobs("interrupted: the server restarted before the job finished")
    if interrupted:
        log.warning("marked %d interrupted jobs failed: %s", len(interrupted), interrupted)
    runner = Runner(store, default_workers() if workers is None else workers)
    web = WebState(store, runner, lim, Tokens(token) if token is not None else None)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        yield
        await run_in_threadpool(runner.shutdown)

    app = FastAPI(
        title="sprayplan",
        version=__version__,
        description="Mission assignment and path planning for precision spraying by several "
                    "quadcopters: upload targets, plan in the background, download the plan.",
        lifespan=lifespan,
        docs_url=None, redoc_url=None,  # served from packaged assets: pages.mount_static
    )
    app.state.web = web
    app.state.store, app.state.runner, app.state.limits = store, runner, lim
    app.state.tokens = web.tokens
    app.state.stopping = lambda: False  # the serve command points this at uvicorn's exit flag
    # the last added runs first: headers, Host, token and cross-site guard, body size, depth
    app.add_middleware(JsonDepthLimit)
    app.add_middleware(BodyLimit, max_bytes=lim.max_body_bytes)
    app.add_middleware(Guard, tokens=web.tokens)
    if allowed_hosts is not None:
        app.add_middleware(HostCheck, allowed=allowed_hosts)
    app.add_middleware(SecurityHeaders)
    _add_error_handlers(app)

    api = APIRouter(prefix="/api", responses=responses(400, 401, 403, 413, 422))
    for area in ROUTERS:
        api.include_router(area.router(web))
    app.include_router(api)
    app.include_router(live_router, responses=responses(400, 401, 403, 404, 422))
    app.include_router(pages.router(web))
    pages.mount_static(app)
    return app


def _add_error_handlers(app: FastAPI) -> None:
    """Every error answer as ``{"detail", "field"}`` (see schemas.ErrorBody); library
    errors name their field plainly (``dose``), which is the API's name too."""
    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        log.error("internal error on %s %s", request.method, request.url.path, exc_info=exc)
        r = error_response(500, f"internal error: {type(exc).__name__}", None)
        r.headers["X-Content-Type-Options"] = "nosniff"  # answered outside the middleware
        return r

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errs = exc.errors()
        first = errs[0] if errs else {"loc": ("body",), "msg": "invalid request"}
        field = field_name(first.get("loc", ()))
        msg = str(first.get("msg", "invalid value"))
        return error_response(422, f"field '{field}': {msg}", field,
                      errors=[{"field": field_name(e.get("loc", ())), "message": e.get("msg")}
                              for e in errs])

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        # the framework's own errors (unreadable body, unknown route) in the same shape
        r = error_response(exc.status_code, str(exc.detail), "body" if exc.status_code == 400 else None)
        r.headers.update(exc.headers or {})
        return r

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError) -> JSONResponse:
        return error_response(422, str(exc), exc.field)

    @app.exception_handler(InfeasibleError)
    async def _infeasible(request: Request, exc: InfeasibleError) -> JSONResponse:
        return error_response(422, str(exc), exc.field)

    @app.exception_handler(ApiError)
    async def _api(request: Request, exc: ApiError) -> JSONResponse:
        return error_response(exc.status, exc.detail, exc.field)
