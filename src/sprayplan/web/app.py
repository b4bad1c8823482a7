"""The HTTP API and the map page: ``create_app(db_path=...)`` builds the FastAPI app.

A thin layer: missions are read by ``sprayplan.io``, plans come from ``sprayplan.solve`` run
in solver processes (jobs.py), every stored plan has passed ``sprayplan.validate``, and
everything is kept in SQLite (store.py).
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import os
import re
import tempfile
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from fastapi import APIRouter, FastAPI, File, Form, Query, Request, UploadFile
from fastapi import Path as PathParam
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse, RedirectResponse, Response, StreamingResponse
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from .. import __version__
from ..demo import demo_mission
from ..errors import InfeasibleError, InputError, SprayplanError
from ..fleet import PRESETS, fleet_from_dict
from ..io import (
    TARGET_FORMATS,
    apply_doses,
    apply_fleet,
    mission_from_dict,
    mission_to_dict,
    plan_from_dict,
    read_mission,
)
from ..io._values import point
from ..io.mission_json import check_counts, parse_json
from ..mission import Mission
from ..plan import Plan
from ..solvers import DEFAULT_METHOD, METHODS
from ..structured import load_data
from ..validate import validate
from . import exports
from .jobs import Runner
from .limits import BodyLimit, JsonDepthLimit, Limits
from .live import router as live_router
from .security import COOKIE, LOGIN_PATH, Guard, HostCheck, SecurityHeaders, Tokens
from .store import ACTIVE, QUEUED, TERMINAL, JobRow, MissionRow, PlanRow, Store, finite_json

log = logging.getLogger("sprayplan")

STATIC = resources.files("sprayplan.web") / "static"
CSP = ("default-src 'self'; img-src 'self' data: blob:; style-src 'self'; script-src 'self'; "
       "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'")



_Row = TypeVar("_Row")


def _found(row: _Row | None, what: str, ident: int) -> _Row:
    """``row``, or a 404 naming the ``what`` id that matched nothing."""
    if row is None:
        raise ApiError(404, f"{what} {ident} not found", f"{what}_id")
    return row

def default_db_path() -> Path:
    """``$XDG_DATA_HOME/sprayplan/sprayplan.db`` (``~/.local/share/...`` by default)."""
    root = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(root) / "sprayplan" / "sprayplan.db"


def default_workers() -> int:
    """One solver process per core, leaving one core to the server (at least one)."""
    return max(1, (os.cpu_count() or 2) - 1)


# request bodies -------------------------------------------------------------------------
MAX_ID = 2**63 - 1  # SQLite's largest integer
MAX_SEED = 2**32 - 1
MAX_SECONDS = Limits.max_seconds
MAX_SPEED = Limits.max_speed
MAX_LITRES = Limits.max_litres
Id = Annotated[int, PathParam(ge=1, le=MAX_ID)]
Limit = Annotated[int, Query(ge=1, le=1000, description="at most this many, newest first")]
JobStatus = Literal["queued", "running", "done", "failed", "cancelled"]


class Body(BaseModel):
    """JSON request bodies: types as declared (``"dose": false`` is not a number), finite."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False)


class DroneFields(Body):
    """The fleet model's figures (see ``sprayplan.fleet.Drone``); each one given is set on
    every drone, a field left out keeps each drone's own value."""

    preset: str | None = Field(None, max_length=40, description="drone model for every drone, "
                               "one of GET /api/presets (its figures replace the drones')")
    tank: float | None = Field(None, gt=0, le=MAX_LITRES, description="spray tank, litres "
                               "(null: unlimited)")
    reserve: float | None = Field(None, ge=0, le=MAX_SECONDS, description="endurance kept "
                                  "back per sortie, s")
    swap_time: float | None = Field(None, ge=0, le=MAX_SECONDS, description="battery swap "
                                    "and refill between two sorties, s")
    climb_speed: float | None = Field(None, gt=0, le=MAX_SPEED, description="vertical climb "
                                      "rate, m/s (null: the cruise speed)")
    descent_speed: float | None = Field(None, gt=0, le=MAX_SPEED, description="vertical "
                                        "descent rate, m/s")
    dose: float | None = Field(None, ge=0, le=MAX_LITRES, description="litres per target "
                               "(replaces the mission's doses)")
    flow_rate: float | None = Field(None, gt=0, le=MAX_LITRES, description="pump flow, L/min: "
                                    "spray times are derived from the doses")


class FleetOverrides(DroneFields):
    """Fleet parameters that replace the mission's own; a field left out keeps its value.
    ``endurance: null`` means unlimited."""

    drones: int | None = Field(None, ge=1, le=Limits.max_drones, description="number of "
                               "quadcopters (a new number copies the first drone)")
    speed: float | None = Field(None, gt=0, le=MAX_SPEED, description="cruise speed, m/s")
    spray_time: float | None = Field(None, ge=0, le=MAX_SECONDS, description="spray (hover) "
                                     "time per target, s")
    endurance: float | None = Field(None, gt=0, le=MAX_SECONDS, description="working time "
                                    "per sortie, s")


class SolverOptions(Body):
    method: str = Field(DEFAULT_METHOD, max_length=40, description="planning method, one of "
                        "GET /api/methods")
    time_limit: float | None = Field(None, gt=0, le=Limits.max_time_limit, description="search "
                                     "time limit, s (GET /api/limits)")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="random seed")


class JobRequest(FleetOverrides, SolverOptions):
    mission_id: int = Field(ge=1, le=MAX_ID, description="the mission to plan")


class FailRequest(SolverOptions):
    drone: int = Field(ge=0, le=Limits.max_drones - 1, description="the drone that fails "
                       "(0-based)")
    time: float = Field(ge=0, le=MAX_SECONDS, description="when it fails, s after takeoff")


class DemoRequest(DroneFields):
    n: int = Field(163, ge=1, le=10**6, description="number of trees (at most GET /api/limits)")
    field_seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the generated field")
    drones: int = Field(3, ge=1, le=Limits.max_drones)
    speed: float = Field(1.0, gt=0, le=MAX_SPEED)
    spray_time: float = Field(0.0, ge=0, le=MAX_SECONDS)
    endurance: float | None = Field(None, gt=0, le=MAX_SECONDS)


class ErrorBody(BaseModel):
    """Every error answer: a one-line message and the request field it is about."""

    detail: str = Field(description="what is wrong, in one line")
    field: str | None = Field(description="the request field (or header) at fault, if any")
    errors: list[dict[str, Any]] | None = Field(None, description="every invalid field "
                                                "(validation errors only)")


_COORD = {"type": "number", "minimum": -Limits.max_coordinate, "maximum": Limits.max_coordinate,
          "description": "metres; targets within GET /api/limits max_distance of the base"}
_POINT = {"type": "array", "items": _COORD, "minItems": 2, "maxItems": 3}
_SPRAY = {"type": "number", "minimum": 0, "maximum": MAX_SECONDS}
_DOSE = {"type": "number", "minimum": 0, "maximum": MAX_LITRES}
MISSION_BODY = {"required": True, "content": {"application/json": {"schema": {
    "type": "object", "required": ["base", "targets"],
    "description": "a mission file (sprayplan.mission/1); fleet, heights, geo, ids as in "
                   "the file format (docs/FORMATS.md)",
    "properties": {
        "format": {"type": "string", "enum": ["sprayplan.mission/1"]},
        "name": {"type": "string", "maxLength": 200},
        "base": _POINT,
        "targets": {"type": "array", "items": _POINT, "minItems": 1},
        "spray_time": {"anyOf": [_SPRAY, {"type": "array", "items": _SPRAY}]},
        "dose": {"anyOf": [_DOSE, {"type": "array", "items": _DOSE}]},
        "drones": {"type": "integer", "minimum": 1, "maximum": Limits.max_drones},
        "speed": {"type": "number", "minimum": Limits.min_speed, "maximum": MAX_SPEED},
        "endurance": {"type": ["number", "null"], "exclusiveMinimum": 0,
                      "maximum": MAX_SECONDS},
    }}}}}


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    what = {400: "bad request (an invalid Host header)", 401: "an access token is needed",
            403: "refused: a cross-site request, or the header X-Sprayplan is missing",
            404: "not found", 409: "conflict with the job's or mission's state",
            413: "request body too large", 422: "invalid input (the field is named)",
            429: "too many jobs queued or running", 503: "the server is shutting down"}
    return {c: {"model": ErrorBody, "description": what[c]} for c in codes}


# the per-drone fields a request may set (besides the preset)
SET_ON_DRONES = ("reserve", "tank", "swap_time", "climb_speed", "descent_speed")


# errors ---------------------------------------------------------------------------------
def _error(status: int, detail: str, field: str | None = None, **extra: Any) -> JSONResponse:
    return JSONResponse({"detail": detail, "field": field, **extra}, status_code=status)


class ApiError(Exception):
    def __init__(self, status: int, detail: str, field: str | None = None) -> None:
        super().__init__(detail)
        self.status, self.detail, self.field = status, detail, field


def _field_name(loc: Any) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie", "form"):
        parts = parts[1:]
    return ".".join(parts) or "body"


# the app --------------------------------------------------------------------------------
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
        docs_url=None, redoc_url=None,  # served from packaged assets: _offline_docs
    )
    app.state.store, app.state.runner, app.state.limits = store, runner, lim
    app.state.stopping = lambda: False  # the serve command points this at uvicorn's exit flag
    tokens = Tokens(token) if token is not None else None
    app.state.tokens = tokens
    # the last added runs first: headers, Host, token and cross-site guard, body size, depth
    app.add_middleware(JsonDepthLimit)
    app.add_middleware(BodyLimit, max_bytes=lim.max_body_bytes)
    app.add_middleware(Guard, tokens=tokens)
    if allowed_hosts is not None:
        app.add_middleware(HostCheck, allowed=allowed_hosts)
    app.add_middleware(SecurityHeaders)

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> JSONResponse:
        log.error("internal error on %s %s", request.method, request.url.path, exc_info=exc)
        r = _error(500, f"internal error: {type(exc).__name__}", None)
        r.headers["X-Content-Type-Options"] = "nosniff"  # answered outside the middleware
        return r

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errs = exc.errors()
        first = errs[0] if errs else {"loc": ("body",), "msg": "invalid request"}
        field = _field_name(first.get("loc", ()))
        msg = str(first.get("msg", "invalid value"))
        return _error(422, f"field '{field}': {msg}", field,
                      errors=[{"field": _field_name(e.get("loc", ())), "message": e.get("msg")}
                              for e in errs])

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        # the framework's own errors (unreadable body, unknown route) in the same shape
        r = _error(exc.status_code, str(exc.detail), "body" if exc.status_code == 400 else None)
        r.headers.update(exc.headers or {})
        return r

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError) -> JSONResponse:
        # the library names some fields as CLI options (--dose); the API's are dose etc.
        field = exc.field
        if field and field.startswith("--"):
            field = field[2:].replace("-", "_")
            exc = InputError(exc.message, file=exc.file, row=exc.row, field=field)
        return _error(422, api_words(str(exc)), field)

    @app.exception_handler(InfeasibleError)
    async def _infeasible(request: Request, exc: InfeasibleError) -> JSONResponse:
        # the limit that bites: the tank (a dose too large) or the battery (out of range)
        return _error(422, api_words(str(exc)), "tank" if " dose, " in str(exc) else "endurance")

    @app.exception_handler(ApiError)
    async def _api(request: Request, exc: ApiError) -> JSONResponse:
        return _error(exc.status, exc.detail, exc.field)

    api = APIRouter(prefix="/api", responses=_errors(400, 401, 403, 413, 422))

    # info ----------------------------------------------------------------------------
    @api.get("/health", tags=["info"])
    def health() -> dict[str, Any]:
        return {"status": "ok", "version": __version__, "queued": runner.queued(),
                "running": runner.running(), "workers": runner.max_workers}

    @api.get("/methods", tags=["info"])
    def methods() -> dict[str, Any]:
        return {"methods": sorted(METHODS), "default": DEFAULT_METHOD}

    @api.get("/limits", tags=["info"])
    def limits_() -> dict[str, Any]:
        return lim.as_dict()

    @api.get("/presets", tags=["info"])
    def presets() -> dict[str, Any]:
        """The drone presets (``sprayplan presets``): figures and where they come from."""
        return {"presets": [{"key": k, "name": p.drone.name, "description": p.description,
                             "sources": list(p.sources), "drone": p.drone.to_dict()}
                            for k, p in sorted(PRESETS.items())]}

    @api.get("/exports", tags=["info"])
    def export_formats() -> dict[str, Any]:
        return {"formats": [_format_dict(f) for f in exports.EXPORTS.values()]}

    # missions ------------------------------------------------------------------------
    def _store_mission(mission: Mission, source: str, name: str | None = None) -> dict[str, Any]:
        if name:
            mission = mission.replace(name=name)
        _check_size(mission, lim)
        lim.check_values(mission)
        row = store.add_mission(mission_to_dict(mission), source)
        return _mission_out(row, full=True)

    @api.post("/missions", status_code=201, tags=["missions"],
              openapi_extra={"requestBody": MISSION_BODY})
    def create_mission(body: dict[str, Any]) -> dict[str, Any]:
        """A mission from its JSON form (``sprayplan.mission/1``: base, targets, spray_time,
        drones, speed, endurance)."""
        check_counts(body, max_drones=lim.max_drones, max_targets=lim.max_targets)
        return _store_mission(mission_from_dict(body), "json")

    @api.post("/missions/upload", status_code=201, tags=["missions"])
    async def upload_mission(
        file: Annotated[UploadFile, File(description="targets: CSV (x,y,z[,id,spray_time]), "
                                         "mission/plan JSON or TSPLIB")],
        base: Annotated[str | None, Form(description="base X,Y[,Z] in metres (needed for CSV)")] = None,
        drones: Annotated[int | None, Form(ge=1)] = None,
        speed: Annotated[float | None, Form(gt=0)] = None,
        spray_time: Annotated[float | None, Form(ge=0)] = None,
        endurance: Annotated[float | None, Form(gt=0)] = None,
        preset: Annotated[str | None, Form(max_length=40, description="drone model, one "
                                           "of GET /api/presets")] = None,
        tank: Annotated[float | None, Form(gt=0, description="spray tank, litres")] = None,
        reserve: Annotated[float | None, Form(ge=0, description="endurance kept back, s")] = None,
        swap_time: Annotated[float | None, Form(ge=0, description="swap between sorties, s")] = None,
        climb_speed: Annotated[float | None, Form(gt=0)] = None,
        descent_speed: Annotated[float | None, Form(gt=0)] = None,
        dose: Annotated[float | None, Form(ge=0, description="litres per target (a dose "
                                           "column in the file wins)")] = None,
        flow_rate: Annotated[float | None, Form(gt=0, description="pump flow, L/min")] = None,
        name: Annotated[str | None, Form(max_length=200)] = None,
        crs: Annotated[str | None, Form(max_length=200, description="CRS of projected x/y "
                                        "columns, e.g. EPSG:2154")] = None,
        columns: Annotated[str | None, Form(max_length=500, description="column mapping, "
                                            "e.g. x=x_l93,y=y_l93,ground_alt=ground_z_m")] = None,
    ) -> dict[str, Any]:
        """A mission from an uploaded target file; form fields override what the file says.

        Geo surveys (lat/lon CSV, x/y CSV with ``crs``, GeoJSON, KML) are planned in a local
        frame around the base and can be exported to flight software."""
        data = await file.read(lim.max_upload_bytes + 1)
        if len(data) > lim.max_upload_bytes:
            raise ApiError(413, f"file too large (the limit is {lim.max_upload_bytes} bytes)", "file")
        filename = file.filename or "upload"
        base_xyz = point(base, field="base") if base and base.strip() else None
        if drones is not None and drones > lim.max_drones:
            raise ApiError(422, f"field 'drones': at most {lim.max_drones} drones", "drones")
        preset = preset.strip() if preset and preset.strip() else None
        # as the CLI: with a preset, speed and endurance override the preset's figures
        fields = {"reserve": reserve, "tank": tank, "swap_time": swap_time,
                  "climb_speed": climb_speed, "descent_speed": descent_speed}
        if preset:
            fields |= {"speed": speed, "endurance": endurance}
        mission = await run_in_threadpool(
            _read_upload, filename, data, lim, base=base_xyz, drones=drones,
            speed=None if preset else speed, spray_time=spray_time,
            endurance=None if preset else endurance,
            crs=crs.strip() if crs and crs.strip() else None,
            columns=columns.strip() if columns and columns.strip() else None,
            preset=preset, drone_fields={k: v for k, v in fields.items() if v is not None},
            dose=dose, flow_rate=flow_rate,
        )
        return _store_mission(mission, f"upload:{Path(filename).name}", name)

    @api.post("/missions/demo", status_code=201, tags=["missions"])
    def demo(req: DemoRequest) -> dict[str, Any]:
        """The built-in demo field (trees on a hillside), as a new mission."""
        if req.n > lim.max_targets:
            raise ApiError(422, f"field 'n': at most {lim.max_targets} targets", "n")
        if req.drones > lim.max_drones:
            raise ApiError(422, f"field 'drones': at most {lim.max_drones} drones", "drones")
        mission = demo_mission(n=req.n, seed=req.field_seed, drones=req.drones, speed=req.speed,
                               spray_time=req.spray_time, endurance=req.endurance)
        given = set(req.model_fields_set)
        if req.preset:  # the preset's speed and endurance unless given
            given -= {"drones"}
        else:
            given -= {"drones", "speed", "endurance", "spray_time"}
        mission = _refit(mission, req, given, spray_given="spray_time" in req.model_fields_set)
        return _store_mission(mission, "demo")

    @api.get("/missions", tags=["missions"])
    def list_missions(limit: Limit = 100) -> dict[str, Any]:
        return {"missions": [_mission_out(m) for m in store.missions(limit)]}

    @api.get("/missions/{mission_id}", tags=["missions"], responses=_errors(404))
    def get_mission(mission_id: Id) -> dict[str, Any]:
        return _mission_out(_mission(mission_id), full=True)

    @api.delete("/missions/{mission_id}", status_code=204, tags=["missions"],
                responses=_errors(404, 409))
    def delete_mission(mission_id: Id) -> Response:
        _mission(mission_id)
        if any(j.mission_id == mission_id and j.status in ACTIVE for j in store.jobs(1000)):
            raise ApiError(409, f"mission {mission_id} has a job in progress; cancel it first")
        store.delete_mission(mission_id)
        return Response(status_code=204)

    def _mission(mission_id: int) -> MissionRow:
        return _found(store.mission(mission_id), "mission", mission_id)

    # jobs ----------------------------------------------------------------------------
    def _solver_options(opts: SolverOptions) -> tuple[str, float]:
        if opts.method not in METHODS:
            raise ApiError(422, f"field 'method': unknown method {opts.method!r} "
                           f"(known: {', '.join(sorted(METHODS))})", "method")
        tl = lim.default_time_limit if opts.time_limit is None else opts.time_limit
        if tl > lim.max_time_limit:
            raise ApiError(422, f"field 'time_limit': at most {lim.max_time_limit:g} s", "time_limit")
        return opts.method, tl

    def _submit(kind: str, mission_id: int, request: dict[str, Any], payload: dict[str, Any],
                time_limit: float, parent_plan_id: int | None = None) -> dict[str, Any]:
        if store.count_active_jobs() - runner.unsaved() >= lim.max_active_jobs:
            raise ApiError(429, f"too many jobs queued or running (the limit is "
                           f"{lim.max_active_jobs}); wait or cancel one")
        job = store.add_job(kind, mission_id, request, parent_plan_id)
        try:
            runner.submit(job.id, payload, lim.job_timeout(time_limit))
        except RuntimeError as e:
            store.job_finished(job.id, "failed", error=str(e))
            raise ApiError(503, str(e)) from None
        return _job_out(store.job(job.id) or job, runner)

    @api.post("/jobs", status_code=202, tags=["jobs"], responses=_errors(404, 429, 503))
    def create_job(req: JobRequest) -> dict[str, Any]:
        """Plan a mission in the background; follow it with GET /api/jobs/{id} or its events."""
        row = _mission(req.mission_id)
        method, tl = _solver_options(req)
        mission = _apply_fleet(mission_from_dict(row.body), req, lim)
        lim.check_values(mission)
        mission.check_feasible()
        request = req.model_dump(exclude_unset=True) | {"method": method, "time_limit": tl}
        payload = {"kind": "plan", "mission": mission_to_dict(mission), "method": method,
                   "time_limit": tl, "seed": req.seed}
        return _submit("plan", row.id, request, payload, tl)

    @api.get("/jobs", tags=["jobs"])
    def list_jobs(limit: Limit = 100, status: JobStatus | None = None) -> dict[str, Any]:
        return {"jobs": [_job_out(j, runner) for j in store.jobs(limit, status)]}

    @api.get("/jobs/{job_id}", tags=["jobs"], responses=_errors(404))
    def get_job(job_id: Id) -> dict[str, Any]:
        return _job_out(_job(job_id), runner)

    @api.post("/jobs/{job_id}/cancel", tags=["jobs"], responses=_errors(404, 409))
    def cancel_job(job_id: Id) -> dict[str, Any]:
        job = _job(job_id)
        if job.status in TERMINAL or not runner.cancel(job_id):
            raise ApiError(409, f"job {job_id} is already {job.status}")
        return _job_out(_job(job_id), runner)

    @api.get("/jobs/{job_id}/events", tags=["jobs"], response_class=StreamingResponse,
             responses={200: {"content": {"text/event-stream": {}}}, **_errors(404)})
    async def job_events(job_id: Id, request: Request) -> StreamingResponse:
        """Server-sent events: ``progress`` with the job whenever it changes, then ``end``."""
        await run_in_threadpool(_job, job_id)  # 404 before the stream starts

        async def stream() -> AsyncIterator[str]:
            seen, idle = -1, 0.0
            while True:
                live = runner.live(job_id)
                if live is None or live.ended.is_set():
                    job = await run_in_threadpool(_job, job_id)
                    yield _sse("end", _job_out(job, runner))
                    return
                if live.version != seen:
                    seen, idle = live.version, 0.0
                    job = await run_in_threadpool(_job, job_id)
                    yield _sse("progress", _job_out(job, runner))
                elif idle >= 15:
                    idle = 0.0
                    yield ": keep-alive\n\n"
                if await request.is_disconnected() or app.state.stopping():
                    return
                await asyncio.sleep(0.2)
                idle += 0.2

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    def _job(job_id: int) -> JobRow:
        return _found(store.job(job_id), "job", job_id)

    # plans ---------------------------------------------------------------------------
    def _plan_row(plan_id: int) -> PlanRow:
        return _found(store.plan(plan_id), "plan", plan_id)

    def _load_plan(row: PlanRow) -> Plan:
        plan, reported = plan_from_dict(row.body)
        return validate(plan, reported)

    @api.get("/plans", tags=["plans"])
    def list_plans(mission_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
                   limit: Limit = 100) -> dict[str, Any]:
        rows = store.plans(mission_id, limit)
        return {"plans": [_plan_out(r, full=False) for r in rows]}

    @api.get("/plans/{plan_id}", tags=["plans"], responses=_errors(404))
    def get_plan(plan_id: Id) -> dict[str, Any]:
        """The plan (``sprayplan.plan/1`` JSON under ``plan``) and a per-drone summary."""
        return _plan_out(_plan_row(plan_id), full=True)

    @api.get("/plans/{plan_id}/exports/{fmt}", tags=["plans"],
             responses={200: {"content": {"application/octet-stream": {}}}, **_errors(404)})
    def export_plan(plan_id: Id, fmt: Annotated[str, PathParam(max_length=40)]) -> Response:
        """Download the plan as ``fmt`` (see GET /api/exports), or ``zip`` for all formats."""
        row = _plan_row(plan_id)
        if fmt != "zip" and fmt not in exports.EXPORTS:
            known = ", ".join([*exports.EXPORTS, "zip"])
            raise ApiError(404, f"unknown export format {fmt!r} (known: {known})", "fmt")
        plan = _load_plan(row)
        stem = _stem(row)
        if fmt == "zip":
            data, media, name = exports.zip_all(plan, row.solver, stem), "application/zip", f"{stem}.zip"
        else:
            f = exports.EXPORTS[fmt]
            try:
                data = f.render(plan, row.solver)
            except SprayplanError as e:
                raise ApiError(422, f"cannot export plan {plan_id} as {fmt}: {e}", "fmt") from None
            media, name = f.media_type, stem + f.suffix
        return Response(data, media_type=media,
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    @api.post("/plans/{plan_id}/fail", status_code=202, tags=["plans"],
              responses=_errors(404, 429, 503))
    def fail_drone(plan_id: Id, req: FailRequest) -> dict[str, Any]:
        """Drone ``drone`` fails at ``time``: the simulator flies the plan to ``time`` and
        re-plans the others from where they are, in the background (``sprayplan.web.replan``)."""
        row = _plan_row(plan_id)
        m = int(row.body["mission"]["drones"])
        if req.drone >= m:
            raise ApiError(422, f"field 'drone': must be one of 0..{m - 1}", "drone")
        _check_fail_time(row, req.time)
        method, tl = _solver_options(req)
        request = req.model_dump() | {"method": method, "time_limit": tl}
        payload = {"kind": "replan", "plan": row.body, "drone": req.drone, "time": req.time,
                   "method": method, "time_limit": tl, "seed": req.seed}
        return _submit("replan", row.mission_id, request, payload, tl, parent_plan_id=plan_id)

    _add_history_routes(api, store, lim)
    _add_background_routes(api, store, lim)
    _add_fleet_route(api, store, lim)
    app.include_router(api)
    app.include_router(live_router, responses=_errors(400, 401, 403, 404, 422))
    _offline_docs(app)

    # the one-time login link (with an access token) ------------------------------------
    @app.get(LOGIN_PATH + "{code}", include_in_schema=False)
    def login(code: Annotated[str, PathParam(max_length=100)]) -> Response:
        if tokens is None or not tokens.redeem(code):
            raise ApiError(403, "this login link is unknown, used or expired: ask the server "
                           "for a new one (POST /api/login-link with the token)", "code")
        r = RedirectResponse("/", status_code=303)
        r.set_cookie(COOKIE, tokens.session, httponly=True, samesite="strict", path="/")
        return r

    @app.post("/api/login-link", include_in_schema=False)
    def login_link() -> dict[str, Any]:
        """A new one-time login link (needs the token, so only with one)."""
        if tokens is None:
            raise ApiError(404, "this server has no access token", None)
        return {"url": f"{LOGIN_PATH}{tokens.new_code()}"}

    # the page ------------------------------------------------------------------------
    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(str(STATIC / "index.html"), headers={"Content-Security-Policy": CSP})

    app.mount("/static", StaticFiles(directory=str(STATIC)), name="static")
    return app


# helpers --------------------------------------------------------------------------------
def _read_upload(filename: str, data: bytes, lim: Limits, **options: Any) -> Mission:
    """Read an upload with the library's own readers (by extension), errors named by the
    upload's file name; a mission or plan JSON's counts are checked first."""
    ext = Path(filename).suffix.lower()
    if ext not in TARGET_FORMATS:
        known = ", ".join(sorted(TARGET_FORMATS))
        raise InputError(f"unknown file type {ext or '(none)'} (expected one of {known})",
                         file=filename, field="file")
    if ext == ".csv":  # one target per line: more lines than targets allowed, refused unread
        lines = data.count(b"\n") + 1
        if lines > lim.max_targets + 1:  # then count only the lines that are not blank
            lines = sum(1 for _ in re.finditer(rb"^[ \t\r]*[^\s]", data, re.M))
        if lines > lim.max_targets + 1:
            raise InputError(f"{lines - 1} rows, the limit is {lim.max_targets} targets",
                             file=filename, field="targets")
    if ext == ".json":
        d = parse_json(data.decode("utf-8", errors="replace"), filename)
        inner = isinstance(d, dict) and str(d.get("format", "")).startswith("sprayplan.plan")
        check_counts(d.get("mission") if inner else d, filename, "mission." if inner else "",
                     max_drones=lim.max_drones, max_targets=lim.max_targets)
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", Path(filename).name)[:100]
    with tempfile.TemporaryDirectory(prefix="sprayplan-upload-") as tmp:
        path = Path(tmp) / safe
        path.write_bytes(data)
        try:
            return read_mission(path, **options)
        except InputError as e:
            if e.file is None or e.file == str(path):
                raise InputError(e.message, file=filename, row=e.row, field=e.field) from None
            raise


def _check_size(mission: Mission, lim: Limits) -> None:
    if mission.n > lim.max_targets:
        raise ApiError(422, f"field 'targets': {mission.n} targets, the limit is {lim.max_targets}",
                       "targets")
    if mission.m > lim.max_drones:
        raise ApiError(422, f"field 'drones': {mission.m} drones, the limit is {lim.max_drones}",
                       "drones")


def _apply_fleet(mission: Mission, o: FleetOverrides, lim: Limits) -> Mission:
    """The stored mission with a job's overrides: only the fields given change, each drone
    keeps its other figures (a new drone count copies the first drone)."""
    given = set(o.model_fields_set)
    if "spray_time" in given and o.spray_time is not None:
        mission = mission.replace(spray_time=np.full(mission.n, float(o.spray_time)))
    if o.drones is not None and o.drones > lim.max_drones:
        raise ApiError(422, f"field 'drones': at most {lim.max_drones} drones", "drones")
    if o.drones is not None and o.drones != mission.m and not o.preset:
        mission = mission.replace(drones=tuple(mission.drones[0] for _ in range(o.drones)))
    out = _refit(mission, o, given - {"spray_time"}, spray_given="spray_time" in given)
    _check_size(out, lim)
    return out


def _refit(mission: Mission, o: DroneFields, given: set[str], *, spray_given: bool) -> Mission:
    """``apply_fleet`` (preset, per-drone fields in ``given``) then ``apply_doses`` (dose,
    flow rate) from the library; a field given as null (unlimited tank or endurance, no
    vertical speed) is cleared on every drone."""
    names = [*SET_ON_DRONES, "speed", "endurance"]
    fields = {k: getattr(o, k) for k in names if k in given and hasattr(o, k)}
    preset = o.preset.strip() if o.preset and o.preset.strip() else None
    drones = getattr(o, "drones", None) if preset else None
    mission = apply_fleet(mission, preset=preset, drones=drones, fields=fields)
    cleared = {k: None for k, v in fields.items() if v is None and k != "speed"}
    if cleared:
        mission = mission.replace(drones=tuple(dataclasses.replace(d, **cleared)  # type: ignore[arg-type]
                                               for d in mission.drones))
    if given & {"dose", "flow_rate"}:
        mission = apply_doses(mission, dose=o.dose, flow_rate=o.flow_rate, spray_given=spray_given)
    return mission


def _stem(row: PlanRow) -> str:
    name = str(row.body.get("mission", {}).get("name") or "mission")
    safe = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")[:40] or "mission"
    return f"{safe}_plan{row.id}"


def _format_dict(f: exports.ExportFormat) -> dict[str, Any]:
    return {"key": f.key, "label": f.label, "suffix": f.suffix, "media_type": f.media_type}


def _sse(event: str, data: dict[str, Any]) -> str:
    return f"event: {event}\ndata: {json.dumps(data)}\n\n"


def _mission_out(row: MissionRow, full: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {"id": row.id, "created": row.created, "name": row.name,
                           "source": row.source, "n": row.n, "drones": row.drones}
    if full:
        out["mission"] = row.body
    return out


def _job_out(row: JobRow, runner: Runner) -> dict[str, Any]:
    """A job as the API shows it: the database's record, with what the runner knows newer
    (live status and progress, the place in the queue, an end not yet saved)."""
    out: dict[str, Any] = {
        "id": row.id, "kind": row.kind, "mission_id": row.mission_id,
        "parent_plan_id": row.parent_plan_id, "status": row.status, "created": row.created,
        "started": row.started, "finished": row.finished, "request": row.request,
        "progress": row.progress, "error": row.error, "plan_id": row.plan_id,
        "queue_position": None,
    }
    live = runner.live(row.id)
    if live is not None and not live.ended.is_set():
        out["status"] = live.status
        if live.progress is not None:
            out["progress"] = finite_json(live.progress)
        if live.status == QUEUED:
            out["queue_position"] = runner.position(row.id)
    unsaved = runner.unsaved_end(row.id)
    if unsaved is not None and out["status"] in ACTIVE:
        out["status"], out["error"] = unsaved
    return out


def _plan_out(row: PlanRow, full: bool) -> dict[str, Any]:
    body = row.body
    metrics = body["metrics"]
    out: dict[str, Any] = {
        "id": row.id, "mission_id": row.mission_id, "job_id": row.job_id, "created": row.created,
        "method": row.method, "makespan": row.makespan, "gap": metrics.get("gap"),
        "replan": row.solver.get("replan"), "name": row.name,
    }
    if full:
        out["solver"] = row.solver
        plan = plan_from_dict(body)[0]
        out.update(_plan_summary(plan))
        out["exports"] = [{**_format_dict(f), "url": f"/api/plans/{row.id}/exports/{f.key}",
                           **_export_status(f, plan)} for f in exports.EXPORTS.values()]
        out["exports"].append({"key": "zip", "label": "All formats (zip)", "suffix": ".zip",
                               "media_type": "application/zip",
                               "url": f"/api/plans/{row.id}/exports/zip"})
        out["plan"] = body
    return out


def _plan_summary(plan: Plan) -> dict[str, Any]:
    """Per drone and per sortie figures, from the plan itself (as ``sprayplan.report``):
    litres are null when the mission has no doses; battery and tank are the fractions of
    the endurance and of the tank one sortie uses (null when unlimited)."""
    met, mission = plan.metrics, plan.mission
    dosed = bool(np.any(mission.dose > 0))
    drones = []
    for k, r in enumerate(plan.routes):
        d = mission.drones[r.drone]
        drones.append({
            "drone": r.drone, "name": d.name, "preset": d.preset or None,
            "targets": len(r.targets), "sorties": len(r.sorties),
            "working_time": met.working_time[k], "flight_time": met.flight_time[k],
            "spray_time": met.spray_time[k], "swap_time": met.swap_time[k],
            "litres": float(sum(met.sortie_litres[k])) if dosed else None,
        })
    sorties = []
    for st in plan.sortie_schedule():
        d = mission.drones[st.drone]
        r = plan.routes[st.drone]
        t = met.sortie_times[st.drone][st.sortie]
        litres = met.sortie_litres[st.drone][st.sortie]
        sorties.append({
            "drone": st.drone, "sortie": st.sortie, "targets": len(r.sorties[st.sortie]),
            "litres": litres if dosed else None, "time": t,
            "battery": t / d.endurance if d.endurance else None,
            "tank": litres / d.tank if d.tank and dosed else None,
            "takeoff": st.takeoff, "landing": st.landing,
        })
    return {"drones": drones, "sorties": sorties,
            "totals": {"sorties": len(sorties),
                       "swaps": sum(max(0, len(r.sorties) - 1) for r in plan.routes),
                       "litres": mission.total_dose if dosed else None}}


# plain words ----------------------------------------------------------------------------
_CLI_FLAG = re.compile(r"--([a-z][a-z-]*)")
_NUMPY_REPR = re.compile(r"np\.(?:float|int)\d*\(([^()]*)\)")


def api_words(message: str) -> str:
    """A library message in the API's words: CLI options become field names ('--base' ->
    'base', '--flow-rate' -> 'flow_rate') and numpy reprs plain numbers."""
    message = _NUMPY_REPR.sub(lambda m: _plain_number(m.group(1)), message)
    return _CLI_FLAG.sub(lambda m: "'" + m.group(1).replace("-", "_") + "'", message)


def _plain_number(text: str) -> str:
    try:
        return f"{float(text):.6g}"
    except ValueError:
        return text


def _export_status(f: exports.ExportFormat, plan: Plan) -> dict[str, Any]:
    """Whether the plan can be exported as ``f``, and why not."""
    if f.needs_geo and plan.mission.geo is None:
        return {"available": False,
                "reason": "flight-software formats need a geo-referenced survey (lat/lon, or "
                          "x/y with a CRS), and this mission is in local metres"}
    return {"available": True, "reason": None}


def _check_fail_time(row: PlanRow, t: float) -> None:
    makespan = float(row.body["metrics"]["makespan"])
    if t > makespan:
        raise ApiError(422, f"field 'time': {t:g} s is after the plan's end ({makespan:.1f} s), "
                       "when every drone has landed", "time")


# history: a mission's plans and jobs; renaming and deleting ------------------------------


class RenameRequest(Body):
    name: str = Field(max_length=200, description="the new name (empty: no name)")


def _add_history_routes(api: APIRouter, store: Store, lim: Limits) -> None:
    def mission_row(mission_id: Id) -> MissionRow:
        return _found(store.mission(mission_id), "mission", mission_id)

    def plan_row(plan_id: Id) -> PlanRow:
        return _found(store.plan(plan_id), "plan", plan_id)

    @api.get("/missions/{mission_id}/history", tags=["missions"], responses=_errors(404))
    def mission_history(mission_id: Id) -> dict[str, Any]:
        """The mission's plans, oldest first, each with the plan it re-plans
        (``parent_plan_id``, for a what-if drone failure), and the jobs that made no plan
        (failed, cancelled, or still queued or running)."""
        row = mission_row(mission_id)
        jobs = store.mission_jobs(mission_id)
        by_id = {j.id: j for j in jobs}
        plans = []
        for p in sorted(store.plans(mission_id, 1000), key=lambda p: p.id):
            job = by_id.get(p.job_id) if p.job_id is not None else None
            replan = p.solver.get("replan")
            plans.append({
                "id": p.id, "name": p.name, "created": p.created, "method": p.method,
                "makespan": p.makespan, "gap": p.body["metrics"].get("gap"), "job_id": p.job_id,
                "parent_plan_id": job.parent_plan_id if job else None,
                "replan": None if not replan else {"failed_drone": replan.get("failed_drone"),
                                                   "at": replan.get("at")},
            })
        pending = [{"id": j.id, "kind": j.kind, "status": j.status, "created": j.created,
                    "finished": j.finished, "error": j.error, "parent_plan_id": j.parent_plan_id}
                   for j in sorted(jobs, key=lambda j: j.id) if j.plan_id is None]
        bg = store.background(mission_id)
        return {"mission": _mission_out(row), "plans": plans, "jobs": pending,
                "background": None if bg is None else _background_out(bg)}

    @api.patch("/missions/{mission_id}", tags=["missions"], responses=_errors(404))
    def rename_mission(mission_id: Id, req: RenameRequest) -> dict[str, Any]:
        mission_row(mission_id)
        store.rename_mission(mission_id, req.name.strip())
        return _mission_out(mission_row(mission_id))

    @api.patch("/plans/{plan_id}", tags=["plans"], responses=_errors(404))
    def rename_plan(plan_id: Id, req: RenameRequest) -> dict[str, Any]:
        plan_row(plan_id)
        store.rename_plan(plan_id, req.name.strip() or None)
        return _plan_out(plan_row(plan_id), full=False)

    @api.delete("/plans/{plan_id}", status_code=204, tags=["plans"], responses=_errors(404))
    def delete_plan(plan_id: Id) -> Response:
        """Delete a plan; its re-plans stay (each is self-contained), the job that made it
        is kept with no plan."""
        plan_row(plan_id)
        store.delete_plan(plan_id)
        return Response(status_code=204)


def _add_fleet_route(api: APIRouter, store: Store, lim: Limits) -> None:
    @api.post("/missions/{mission_id}/fleet", status_code=201, tags=["missions"],
              responses=_errors(404))
    async def upload_fleet(
        mission_id: Id,
        file: Annotated[UploadFile, File(description="a fleet file, JSON or YAML (as "
                                         "'sprayplan plan --fleet')")],
    ) -> dict[str, Any]:
        """A new mission: this one's targets and base with the fleet file's drones."""
        row = _found(store.mission(mission_id), "mission", mission_id)
        data = await file.read(lim.max_upload_bytes + 1)
        if len(data) > lim.max_upload_bytes:
            raise ApiError(413, f"file too large (the limit is {lim.max_upload_bytes} bytes)", "file")
        name = Path(file.filename or "fleet.json").name
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InputError("not a text file (expected JSON or YAML)", file=name, field="file") from None
        raw = _fleet_data(text, name)
        _check_fleet_count(raw, name, lim)
        fleet = fleet_from_dict(raw, file=name)
        mission = apply_fleet(mission_from_dict(row.body), fleet=fleet)
        _check_size(mission, lim)
        new = store.add_mission(mission_to_dict(mission), f"fleet:{name}")
        return _mission_out(new, full=True)


def _fleet_data(text: str, name: str) -> Any:
    """A fleet file's parsed JSON or YAML (by its extension), before any drone is built."""
    return load_data(text, name, "YAML fleet files")


def _check_fleet_count(raw: Any, name: str, lim: Limits) -> None:
    """At most ``lim.max_drones`` drones, counted before they are built (``count`` repeats)."""
    entries = raw.get("drones") if isinstance(raw, dict) else raw
    if not isinstance(entries, list):
        return  # fleet_from_dict names the problem
    total = 0
    for e in entries:
        c = e.get("count", 1) if isinstance(e, dict) else 1
        total += c if isinstance(c, int) and not isinstance(c, bool) and c > 0 else 1
        if total > lim.max_drones:
            raise InputError(f"the fleet lists more than {lim.max_drones} drones (the limit)",
                             file=name, field="drones")


# map backgrounds ------------------------------------------------------------------------
def _background_out(bg: Any) -> dict[str, Any]:
    return {"bounds": bg.bounds, "source": bg.source, "created": bg.created,
            "url": f"/api/missions/{bg.mission_id}/background.png?v={int(bg.created * 1000)}"}


def _add_background_routes(api: APIRouter, store: Store, lim: Limits) -> None:
    from .background import orthophoto_png

    def mission_row(mission_id: Id) -> MissionRow:
        return _found(store.mission(mission_id), "mission", mission_id)

    @api.post("/missions/{mission_id}/background", status_code=201, tags=["missions"],
              responses=_errors(404))
    async def upload_background(
        mission_id: Id,
        file: Annotated[UploadFile, File(description="an orthophoto GeoTIFF (any CRS) "
                                         "that covers the mission")],
    ) -> dict[str, Any]:
        """A map background: the GeoTIFF is reprojected into the mission's frame and kept
        as a PNG (``GET .../background.png``) with its bounds in metres."""
        row = mission_row(mission_id)
        mission = mission_from_dict(row.body)
        if mission.geo is None:
            raise ApiError(422, "field 'file': this mission is in local metres; a background "
                           "image needs a geo-referenced survey (lat/lon, or x/y with a CRS)",
                           "file")
        data = await file.read(lim.max_upload_bytes + 1)
        if len(data) > lim.max_upload_bytes:
            raise ApiError(413, f"file too large (the limit is {lim.max_upload_bytes} bytes)", "file")
        pts = np.vstack([mission.base[None, :2], mission.targets[:, :2]])
        extent = (float(pts[:, 0].min()), float(pts[:, 1].min()),
                  float(pts[:, 0].max()), float(pts[:, 1].max()))
        name = Path(file.filename or "background.tif").name
        png, bounds = await run_in_threadpool(orthophoto_png, data, name, mission.geo, extent)
        store.set_background(mission_id, png, bounds, name)
        bg = store.background(mission_id)
        assert bg is not None
        return _background_out(bg)

    @api.get("/missions/{mission_id}/background.png", tags=["missions"],
             responses={200: {"content": {"image/png": {}}}, **_errors(404)})
    def background_png(mission_id: Id) -> Response:
        bg = store.background(mission_row(mission_id).id)
        if bg is None:
            raise ApiError(404, f"mission {mission_id} has no background image", "mission_id")
        return Response(bg.png, media_type="image/png",
                        headers={"Cache-Control": "private, max-age=86400"})

    @api.delete("/missions/{mission_id}/background", status_code=204, tags=["missions"],
                responses=_errors(404))
    def delete_background(mission_id: Id) -> Response:
        store.delete_background(mission_row(mission_id).id)
        return Response(status_code=204)


# API docs without a CDN -----------------------------------------------------------------
DOCS_ASSETS = "/static-docs"


def _offline_docs(app: FastAPI) -> None:
    """``/docs`` (Swagger UI) and ``/redoc`` from the assets that the ``fastapi-offline``
    package ships, so the docs load with no internet."""
    from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html

    assets = resources.files("fastapi_offline") / "static"
    app.mount(DOCS_ASSETS, StaticFiles(directory=str(assets)), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> Response:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json", title=f"{app.title}: API",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon.png",
            swagger_ui_parameters={"validatorUrl": None})  # no badge from the validator site

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> Response:
        return get_redoc_html(
            openapi_url=app.openapi_url or "/openapi.json", title=f"{app.title}: API",
            redoc_js_url=f"{DOCS_ASSETS}/redoc.standalone.js",
            redoc_favicon_url=f"{DOCS_ASSETS}/favicon.png", with_google_fonts=False)
