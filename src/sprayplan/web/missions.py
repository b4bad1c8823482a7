"""Routes for missions: from JSON, an upload or the demo field; listing, history,
renaming, deleting, and a new fleet. Form and JSON fields become ``MissionOptions``."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, File, Form, UploadFile
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from ..demo import demo_mission
from ..errors import InputError
from ..fleet import fleet_from_dict
from ..io import TARGET_FORMATS, mission_from_dict, mission_to_dict, read_mission
from ..io._values import point
from ..io.mission_json import check_counts, parse_json
from ..mission import Mission
from ..options import DRONE_OPTIONS, OPTION_NAMES, MissionOptions, apply, apply_fleet
from ..structured import load_data
from .backgrounds import background_out
from .limits import Limits
from .schemas import (
    MISSION_BODY,
    ApiError,
    DemoRequest,
    DroneFields,
    Id,
    Limit,
    RenameRequest,
    responses,
    upload_bytes,
)
from .state import WebState
from .store import ACTIVE, MissionRow


def router(web: WebState) -> APIRouter:
    """The mission routes (under /api)."""
    store, lim, _mission = web.store, web.limits, web.mission
    api = APIRouter()

    def _store_mission(mission: Mission, source: str, name: str | None = None) -> dict[str, Any]:
        if name:
            mission = mission.replace(name=name)
        check_size(mission, lim)
        lim.check_values(mission)
        row = store.add_mission(mission_to_dict(mission), source)
        return mission_out(row, full=True)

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
        unsafe_trees: Annotated[Literal["refuse", "skip"] | None, Form(
            description="geo surveys: 'skip' leaves out the trees whose spray column passes "
            "within 1 m of a taller crown (2 m crowns unless the survey gives them), which the "
            "exports would refuse; they are listed in the mission's 'skipped'")] = None,
    ) -> dict[str, Any]:
        """A mission from an uploaded target file; form fields override what the file says.

        Geo surveys (lat/lon CSV, x/y CSV with ``crs``, GeoJSON, KML) are planned in a local
        frame around the base and can be exported to flight software."""
        data = await upload_bytes(file, lim)
        filename = file.filename or "upload"
        check_drones(drones, lim)
        options = MissionOptions(
            base=point(base, field="base") if base and base.strip() else None,
            drones=drones, speed=speed, spray_time=spray_time, endurance=endurance,
            preset=preset.strip() if preset and preset.strip() else None, tank=tank,
            reserve=reserve, swap_time=swap_time, climb_speed=climb_speed,
            descent_speed=descent_speed, dose=dose, flow_rate=flow_rate,
            crs=crs.strip() if crs and crs.strip() else None,
            columns=columns.strip() if columns and columns.strip() else None,
            unsafe_trees=unsafe_trees)
        mission = await run_in_threadpool(_read_upload, filename, data, lim, options)
        return _store_mission(mission, f"upload:{Path(filename).name}", name)

    @api.post("/missions/demo", status_code=201, tags=["missions"])
    def demo(req: DemoRequest) -> dict[str, Any]:
        """The built-in demo field (trees on a hillside), as a new mission."""
        if req.n > lim.max_targets:
            raise ApiError(422, f"field 'n': at most {lim.max_targets} targets", "n")
        check_drones(req.drones, lim)
        mission = demo_mission(n=req.n, seed=req.field_seed, drones=req.drones, speed=req.speed,
                               spray_time=req.spray_time, endurance=req.endurance)
        mission = apply(mission, options_of(req))
        return _store_mission(mission, "demo")

    @api.get("/missions", tags=["missions"])
    def list_missions(limit: Limit = 100) -> dict[str, Any]:
        return {"missions": [mission_out(m) for m in store.missions(limit)]}

    @api.get("/missions/{mission_id}", tags=["missions"], responses=responses(404))
    def get_mission(mission_id: Id) -> dict[str, Any]:
        return mission_out(_mission(mission_id), full=True)

    @api.delete("/missions/{mission_id}", status_code=204, tags=["missions"],
                responses=responses(404, 409))
    def delete_mission(mission_id: Id) -> Response:
        _mission(mission_id)
        if any(j.mission_id == mission_id and j.status in ACTIVE for j in store.jobs(1000)):
            raise ApiError(409, f"mission {mission_id} has a job in progress; cancel it first")
        store.delete_mission(mission_id)
        return Response(status_code=204)

    @api.get("/missions/{mission_id}/history", tags=["missions"], responses=responses(404))
    def mission_history(mission_id: Id) -> dict[str, Any]:
        """The mission's plans, oldest first, each with the plan it re-plans
        (``parent_plan_id``, for a what-if drone failure), and the jobs that made no plan
        (failed, cancelled, or still queued or running)."""
        row = _mission(mission_id)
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
        return {"mission": mission_out(row), "plans": plans, "jobs": pending,
                "background": None if bg is None else background_out(bg)}

    @api.patch("/missions/{mission_id}", tags=["missions"], responses=responses(404))
    def rename_mission(mission_id: Id, req: RenameRequest) -> dict[str, Any]:
        _mission(mission_id)
        store.rename_mission(mission_id, req.name.strip())
        return mission_out(_mission(mission_id))

    @api.post("/missions/{mission_id}/fleet", status_code=201, tags=["missions"],
              responses=responses(404))
    async def upload_fleet(
        mission_id: Id,
        file: Annotated[UploadFile, File(description="a fleet file, JSON or YAML (as "
                                         "'sprayplan plan --fleet')")],
    ) -> dict[str, Any]:
        """A new mission: this one's targets and base with the fleet file's drones."""
        row = _mission(mission_id)
        data = await upload_bytes(file, lim)
        name = Path(file.filename or "fleet.json").name
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InputError("not a text file (expected JSON or YAML)", file=name, field="file") from None
        raw = _fleet_data(text, name)
        _check_fleet_count(raw, name, lim)
        fleet = fleet_from_dict(raw, file=name)
        mission = apply_fleet(mission_from_dict(row.body), fleet=fleet)
        check_size(mission, lim)
        new = store.add_mission(mission_to_dict(mission), f"fleet:{name}")
        return mission_out(new, full=True)

    return api


def _read_upload(filename: str, data: bytes, lim: Limits, options: MissionOptions) -> Mission:
    """Read an upload with the library's own readers (by suffix), errors named by the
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
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"cannot read: {e}", file=filename) from None
    d = None
    if ext == ".json":  # parsed once: the counts are checked before anything is built
        d = parse_json(text, filename)
        inner = isinstance(d, dict) and str(d.get("format", "")).startswith("sprayplan.plan")
        check_counts(d.get("mission") if inner else d, filename, "mission." if inner else "",
                     max_drones=lim.max_drones, max_targets=lim.max_targets)
    return read_mission(filename, options, text=text, parsed=d)


def check_drones(drones: int | None, lim: Limits) -> None:
    """A request's drone count within the server's limit."""
    if drones is not None and drones > lim.max_drones:
        raise ApiError(422, f"field 'drones': at most {lim.max_drones} drones", "drones")


def check_size(mission: Mission, lim: Limits) -> None:
    """The mission within the server's limits (targets, drones)."""
    if mission.n > lim.max_targets:
        raise ApiError(422, f"field 'targets': {mission.n} targets, the limit is {lim.max_targets}",
                       "targets")
    if mission.m > lim.max_drones:
        raise ApiError(422, f"field 'drones': {mission.m} drones, the limit is {lim.max_drones}",
                       "drones")


def options_of(o: DroneFields) -> MissionOptions:
    """A request's fields as MissionOptions (a request field is the option of its name):
    only the fields given; a drone figure given as null (no tank, no endurance limit, no
    vertical speed) is cleared."""
    values = {k: getattr(o, k) for k in o.model_fields_set if k in OPTION_NAMES}
    unlimited = {k for k, v in values.items() if v is None and k in (*DRONE_OPTIONS, "endurance")}
    preset = values.pop("preset", None)
    return MissionOptions(preset=preset.strip() or None if preset else None,
                          unlimited=frozenset(unlimited),
                          **{k: v for k, v in values.items() if v is not None})


def mission_out(row: MissionRow, full: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {"id": row.id, "created": row.created, "name": row.name,
                           "source": row.source, "n": row.n, "drones": row.drones}
    if full:
        out["mission"] = row.body
    return out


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
