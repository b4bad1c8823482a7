"""The API's request bodies, path and query parameters, and its error answers."""

from __future__ import annotations

from typing import Annotated, Any, Literal, TypeVar

from fastapi import Path as PathParam
from fastapi import Query, UploadFile
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from ..solvers import DEFAULT_METHOD
from .limits import Limits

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


def responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    what = {400: "bad request (an invalid Host header)", 401: "an access token is needed",
            403: "refused: a cross-site request, or the header X-Sprayplan is missing",
            404: "not found", 409: "conflict with the job's or mission's state",
            413: "request body too large", 422: "invalid input (the field is named)",
            429: "too many jobs queued or running", 503: "the server is shutting down"}
    return {c: {"model": ErrorBody, "description": what[c]} for c in codes}


class RenameRequest(Body):
    name: str = Field(max_length=200, description="the new name (empty: no name)")


def error_response(status: int, detail: str, field: str | None = None, **extra: Any) -> JSONResponse:
    return JSONResponse({"detail": detail, "field": field, **extra}, status_code=status)


class ApiError(Exception):
    def __init__(self, status: int, detail: str, field: str | None = None) -> None:
        super().__init__(detail)
        self.status, self.detail, self.field = status, detail, field


def field_name(loc: Any) -> str:
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie", "form"):
        parts = parts[1:]
    return ".".join(parts) or "body"


async def upload_bytes(file: UploadFile, lim: Limits) -> bytes:
    """An uploaded file's content, or a 413 past the server's upload limit."""
    data = await file.read(lim.max_upload_bytes + 1)
    if len(data) > lim.max_upload_bytes:
        raise ApiError(413, f"file too large (the limit is {lim.max_upload_bytes} bytes)", "file")
    return data


_Row = TypeVar("_Row")


def found(row: _Row | None, what: str, ident: int) -> _Row:
    """``row``, or a 404 naming the ``what`` id that matched nothing."""
    if row is None:
        raise ApiError(404, f"{what} {ident} not found", f"{what}_id")
    return row
