"""Routes for jobs (planning in the background, their progress as server-sent events),
plans (summaries from ``sprayplan.report``, exports) and what-if re-plans."""

from __future__ import annotations

import asyncio
import json
import re
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import Response, StreamingResponse
from starlette.concurrency import run_in_threadpool

from ..errors import SprayplanError
from ..io import mission_from_dict, mission_to_dict, plan_from_dict
from ..options import refit
from ..plan import Plan
from ..report import plan_summary
from ..solvers import METHODS
from ..validate import validate
from . import exports
from .jobs import Runner
from .missions import check_drones, check_size, options_of
from .schemas import (
    MAX_ID,
    ApiError,
    FailRequest,
    Id,
    JobRequest,
    JobStatus,
    Limit,
    RenameRequest,
    SolverOptions,
    responses,
)
from .state import WebState
from .store import ACTIVE, QUEUED, TERMINAL, JobRow, PlanRow, finite_json


def router(web: WebState) -> APIRouter:
    """The job and plan routes (under /api)."""
    store, runner, lim = web.store, web.runner, web.limits
    _mission, _job, _plan_row = web.mission, web.job, web.plan
    api = APIRouter()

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

    @api.post("/jobs", status_code=202, tags=["jobs"], responses=responses(404, 429, 503))
    def create_job(req: JobRequest) -> dict[str, Any]:
        """Plan a mission in the background; follow it with GET /api/jobs/{id} or its events."""
        row = _mission(req.mission_id)
        method, tl = _solver_options(req)
        check_drones(req.drones, lim)
        mission = refit(mission_from_dict(row.body), options_of(req))
        check_size(mission, lim)
        lim.check_values(mission)
        mission.check_feasible()
        request = req.model_dump(exclude_unset=True) | {"method": method, "time_limit": tl}
        payload = {"kind": "plan", "mission": mission_to_dict(mission), "method": method,
                   "time_limit": tl, "seed": req.seed}
        return _submit("plan", row.id, request, payload, tl)

    @api.get("/jobs", tags=["jobs"])
    def list_jobs(limit: Limit = 100, status: JobStatus | None = None) -> dict[str, Any]:
        return {"jobs": [_job_out(j, runner) for j in store.jobs(limit, status)]}

    @api.get("/jobs/{job_id}", tags=["jobs"], responses=responses(404))
    def get_job(job_id: Id) -> dict[str, Any]:
        return _job_out(_job(job_id), runner)

    @api.post("/jobs/{job_id}/cancel", tags=["jobs"], responses=responses(404, 409))
    def cancel_job(job_id: Id) -> dict[str, Any]:
        job = _job(job_id)
        if job.status in TERMINAL or not runner.cancel(job_id):
            raise ApiError(409, f"job {job_id} is already {job.status}")
        return _job_out(_job(job_id), runner)

    @api.get("/jobs/{job_id}/events", tags=["jobs"], response_class=StreamingResponse,
             responses={200: {"content": {"text/event-stream": {}}}, **responses(404)})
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
                if await request.is_disconnected() or request.app.state.stopping():
                    return
                await asyncio.sleep(0.2)
                idle += 0.2

        return StreamingResponse(stream(), media_type="text/event-stream",
                                 headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})

    def _load_plan(row: PlanRow) -> Plan:
        plan, reported = plan_from_dict(row.body)
        return validate(plan, reported)

    @api.get("/plans", tags=["plans"])
    def list_plans(mission_id: Annotated[int | None, Query(ge=1, le=MAX_ID)] = None,
                   limit: Limit = 100) -> dict[str, Any]:
        rows = store.plans(mission_id, limit)
        return {"plans": [_plan_out(r, full=False) for r in rows]}

    @api.get("/plans/{plan_id}", tags=["plans"], responses=responses(404))
    def get_plan(plan_id: Id) -> dict[str, Any]:
        """The plan (``sprayplan.plan/2`` JSON under ``plan``) and a per-drone summary."""
        return _plan_out(_plan_row(plan_id), full=True)

    @api.get("/plans/{plan_id}/exports/{fmt}", tags=["plans"],
             responses={200: {"content": {"application/octet-stream": {}}}, **responses(404)})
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
            media, name = f.format.media_type, stem + f.format.suffix
        return Response(data, media_type=media,
                        headers={"Content-Disposition": f'attachment; filename="{name}"'})

    @api.post("/plans/{plan_id}/fail", status_code=202, tags=["plans"],
              responses=responses(404, 429, 503))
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

    @api.patch("/plans/{plan_id}", tags=["plans"], responses=responses(404))
    def rename_plan(plan_id: Id, req: RenameRequest) -> dict[str, Any]:
        _plan_row(plan_id)
        store.rename_plan(plan_id, req.name.strip() or None)
        return _plan_out(_plan_row(plan_id), full=False)

    @api.delete("/plans/{plan_id}", status_code=204, tags=["plans"], responses=responses(404))
    def delete_plan(plan_id: Id) -> Response:
        """Delete a plan; its re-plans stay (each is self-contained), the job that made it
        is kept with no plan."""
        _plan_row(plan_id)
        store.delete_plan(plan_id)
        return Response(status_code=204)

    return api


def _stem(row: PlanRow) -> str:
    name = str(row.body.get("mission", {}).get("name") or "mission")
    safe = re.sub(r"[^A-Za-z0-9_-]+", "-", name).strip("-")[:40] or "mission"
    return f"{safe}_plan{row.id}"


def format_dict(f: exports.ExportFormat) -> dict[str, Any]:
    fmt = f.format
    return {"key": fmt.key, "label": fmt.label, "suffix": fmt.suffix, "media_type": fmt.media_type}


def _sse(event: str, data: dict[str, Any]) -> str:
    return f"event: {event}\ndata: {json.dumps(data)}\n\n"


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
        out.update(plan_summary(plan))
        out["exports"] = [{**format_dict(f), "url": f"/api/plans/{row.id}/exports/{f.format.key}",
                           **_export_status(f, plan)} for f in exports.EXPORTS.values()]
        out["exports"].append({"key": "zip", "label": "All formats (zip)", "suffix": ".zip",
                               "media_type": "application/zip",
                               "url": f"/api/plans/{row.id}/exports/zip"})
        out["plan"] = body
    return out


def _export_status(f: exports.ExportFormat, plan: Plan) -> dict[str, Any]:
    """Whether the plan can be exported as ``f``, and why not."""
    if f.format.needs_geo and plan.mission.geo is None:
        return {"available": False,
                "reason": "flight-software formats need a geo-referenced survey (lat/lon, or "
                          "x/y with a CRS), and this mission is in local metres"}
    return {"available": True, "reason": None}


def _check_fail_time(row: PlanRow, t: float) -> None:
    makespan = float(row.body["metrics"]["makespan"])
    if t > makespan:
        raise ApiError(422, f"field 'time': {t:g} s is after the plan's end ({makespan:.1f} s), "
                       "when every drone has landed", "time")
