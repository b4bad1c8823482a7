"""Routes that describe the server: health, methods, limits, presets, export formats."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from .. import __version__
from ..fleet import PRESETS
from ..solvers import DEFAULT_METHOD, METHODS
from . import exports
from .plans import format_dict
from .state import WebState


def router(web: WebState) -> APIRouter:
    """The info routes (under /api)."""
    runner, lim = web.runner, web.limits
    api = APIRouter(tags=["info"])

    @api.get("/health")
    def health() -> dict[str, Any]:
        return {"status": "ok", "version": __version__, "queued": runner.queued(),
                "running": runner.running(), "workers": runner.max_workers}

    @api.get("/methods")
    def methods() -> dict[str, Any]:
        return {"methods": sorted(METHODS), "default": DEFAULT_METHOD}

    @api.get("/limits")
    def limits_() -> dict[str, Any]:
        return lim.as_dict()

    @api.get("/presets")
    def presets() -> dict[str, Any]:
        """The drone presets (``sprayplan presets``): figures and where they come from."""
        return {"presets": [{"key": k, "name": p.drone.name, "description": p.description,
                             "sources": list(p.sources), "drone": p.drone.to_dict()}
                            for k, p in sorted(PRESETS.items())]}

    @api.get("/exports")
    def export_formats() -> dict[str, Any]:
        return {"formats": [format_dict(f) for f in exports.EXPORTS.values()]}

    return api
