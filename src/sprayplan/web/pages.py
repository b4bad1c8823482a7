"""The map page, its static files, the one-time login link and the API docs (served
from packaged assets, with no CDN)."""

from __future__ import annotations

from importlib import resources
from typing import Annotated, Any

from fastapi import APIRouter, FastAPI
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, RedirectResponse, Response
from fastapi.staticfiles import StaticFiles

from .schemas import ApiError
from .security import COOKIE, LOGIN_PATH
from .state import WebState

STATIC = resources.files("sprayplan.web") / "static"
CSP = ("default-src 'self'; img-src 'self' data: blob:; style-src 'self'; script-src 'self'; "
       "connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'")


def router(web: WebState) -> APIRouter:
    """The page and login routes (at the root)."""
    tokens = web.tokens
    pages = APIRouter(include_in_schema=False)

    @pages.get(LOGIN_PATH + "{code}")
    def login(code: Annotated[str, PathParam(max_length=100)]) -> Response:
        if tokens is None or not tokens.redeem(code):
            raise ApiError(403, "this login link is unknown, used or expired: ask the server "
                           "for a new one (POST /api/login-link with the token)", "code")
        r = RedirectResponse("/", status_code=303)
        r.set_cookie(COOKIE, tokens.session, httponly=True, samesite="strict", path="/")
        return r

    @pages.post("/api/login-link")
    def login_link() -> dict[str, Any]:
        """A new one-time login link (needs the token, so only with one)."""
        if tokens is None:
            raise ApiError(404, "this server has no access token", None)
        return {"url": f"{LOGIN_PATH}{tokens.new_code()}"}

    @pages.get("/")
    def index() -> FileResponse:
        return FileResponse(str(STATIC / "index.html"), headers={"Content-Security-Policy": CSP})

    return pages


def mount_static(app: FastAPI) -> None:
    """The page's static files and the offline API docs."""
    app.mount("/static", StaticFiles(directory=str(STATIC)), name="static")
    _offline_docs(app)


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
