"""Routes for a mission's map background (an orthophoto GeoTIFF, kept as a PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import APIRouter, File, UploadFile
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from ..io import mission_from_dict
from .background import orthophoto_png
from .schemas import ApiError, Id, responses, upload_bytes
from .state import WebState


def background_out(bg: Any) -> dict[str, Any]:
    return {"bounds": bg.bounds, "source": bg.source, "created": bg.created,
            "url": f"/api/missions/{bg.mission_id}/background.png?v={int(bg.created * 1000)}"}


def router(web: WebState) -> APIRouter:
    """The map background routes (under /api)."""
    store, lim, mission_row = web.store, web.limits, web.mission
    api = APIRouter()

    @api.post("/missions/{mission_id}/background", status_code=201, tags=["missions"],
              responses=responses(404))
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
        data = await upload_bytes(file, lim)
        pts = np.vstack([mission.base[None, :2], mission.targets[:, :2]])
        extent = (float(pts[:, 0].min()), float(pts[:, 1].min()),
                  float(pts[:, 0].max()), float(pts[:, 1].max()))
        name = Path(file.filename or "background.tif").name
        png, bounds = await run_in_threadpool(orthophoto_png, data, name, mission.geo, extent)
        store.set_background(mission_id, png, bounds, name)
        bg = store.background(mission_id)
        assert bg is not None
        return background_out(bg)

    @api.get("/missions/{mission_id}/background.png", tags=["missions"],
             responses={200: {"content": {"image/png": {}}}, **responses(404)})
    def background_png(mission_id: Id) -> Response:
        bg = store.background(mission_row(mission_id).id)
        if bg is None:
            raise ApiError(404, f"mission {mission_id} has no background image", "mission_id")
        return Response(bg.png, media_type="image/png",
                        headers={"Cache-Control": "private, max-age=86400"})

    @api.delete("/missions/{mission_id}/background", status_code=204, tags=["missions"],
                responses=responses(404))
    def delete_background(mission_id: Id) -> Response:
        store.delete_background(mission_row(mission_id).id)
        return Response(status_code=204)

    return api
