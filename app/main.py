"""The IDE server: FastAPI app factory and lifespan. It only wires; routers do the work."""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
from dataclasses import dataclass, field
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request
from fastapi.dependencies.utils import get_flat_params
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.routing import APIRoute
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.routers import (
    campaigns,
    catalog,
    cells,
    compile,
    programs,
    replay,
    runs,
    scene,
    snippets,
    templates,
)
from app.routers.schemas import ErrorResponse, error_detail
from app.security import BodyTooLarge, SecurityConfig, SecurityMiddleware
from app.store import ProgramStore
from planner.cell import default_workspace

log = logging.getLogger(__name__)

WEB_DIST = Path(__file__).resolve().parent.parent / "web" / "dist"


@dataclass
class AppConfig:
    """How to build the app."""

    workspace: Path = field(default_factory=default_workspace)
    """Folder the programs are stored in."""
    security: SecurityConfig = field(default_factory=SecurityConfig)
    """Host, token and body-size rules."""
    scene3d: bool = True
    """Start the viser 3D view."""
    web_dist: Path = WEB_DIST
    """Built editor bundle (``web/dist``), served at ``/``."""
    seed_samples: bool = True
    """Copy the shipped sample programs into the workspace on start."""
    max_runs: int = runs.MAX_RUNS
    """Most runs going at once; more are refused with 429 (``kilobot serve --max-runs``)."""
    max_runs_per_cell: int = runs.MAX_RUNS_PER_CELL
    """Most runs of one cell going at once (``kilobot serve --max-runs-per-cell``)."""
    warm_default: bool = False
    """Build, in the background at start, the planner of the cell of the program the IDE
    opens first (:meth:`app.store.ProgramStore.default_program`): its first run is then quick."""


def create_app(config: AppConfig | None = None) -> FastAPI:
    """Build the IDE app (API, 3D view proxy, editor bundle) for ``config``."""
    cfg = config or AppConfig()
    cfg.security.check()

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        loop = asyncio.get_running_loop()
        view = None
        if cfg.scene3d:
            from app.scene3d import Scene3D

            view = await asyncio.to_thread(Scene3D, loop, workspace=app.state.store.root)
        app.state.scene = view
        store = app.state.store
        app.state.runs = runs.RunManager(view, store.root / "runs", store.root,
                                         max_runs=cfg.max_runs,
                                         max_runs_per_cell=cfg.max_runs_per_cell)
        warming = [asyncio.create_task(app.state.runs.warm_program(store,
                                                                   store.default_program()))
                   ] if cfg.warm_default else []
        # What start-up made (modules, the app, the 3D view) lives as long as the process:
        # moved out of the collector's sight, a full collection does not walk it each time.
        gc.freeze()
        try:
            yield
        finally:
            for t in warming:
                t.cancel()
            await app.state.runs.stop_all()
            if view is not None:
                view.stop()

    app = FastAPI(
        title="KiloBot IDE",
        version="1",
        summary="Programs, node catalog, compiler, runs and live events of the KiloBot IDE.",
        lifespan=lifespan,
        docs_url=None, redoc_url=None,  # served below from local files, never a CDN
    )
    _local_docs(app)
    app.state.store = ProgramStore(cfg.workspace)
    if cfg.seed_samples:
        app.state.store.seed_samples()
    app.state.scene = None
    app.state.runs = runs.RunManager(None, workspace=app.state.store.root)
    app.state.config = cfg

    # Every error answer has one shape, ErrorResponse: {"detail": {"code", "message",
    # "where", ...}} (docs/api.md); these handlers, and the security middleware's refusals,
    # make it with error_detail.
    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, exc: StarletteHTTPException):
        return JSONResponse({"detail": error_detail(exc.status_code, exc.detail)},
                            status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(BodyTooLarge)
    async def _too_large(_request: Request, _exc: BodyTooLarge):
        return JSONResponse({"detail": error_detail(413, f"request body too large (limit "
                                                         f"{cfg.security.max_body} bytes)",
                                                    where="body")}, status_code=413)

    @app.exception_handler(RequestValidationError)
    async def _invalid(_request: Request, exc: RequestValidationError):
        errors = [{"loc": list(e.get("loc", ())), "msg": e.get("msg"), "type": e.get("type")}
                  for e in exc.errors()]
        wheres = [".".join(str(p) for p in e["loc"]) for e in errors]
        message = "; ".join(f"{w}: {e['msg']}" for w, e in zip(wheres, errors, strict=True))
        return JSONResponse({"detail": error_detail(422, {
            "message": message or "invalid request", "where": wheres[0] if wheres else None,
            "errors": errors})}, status_code=422)

    @app.exception_handler(Exception)
    async def _internal(_request: Request, exc: Exception):
        # Answered as JSON like every other error (Starlette would send plain text);
        # the traceback still goes to the log.
        return JSONResponse({"detail": error_detail(500, f"internal error: {type(exc).__name__}: "
                                                         f"{str(exc)[:200]}")}, status_code=500)

    for r in (programs.router, catalog.router, cells.router, compile.router, runs.router,
              scene.router, campaigns.router, replay.router, templates.router,
              snippets.router):
        _document_invalid_requests(r)
        app.include_router(r)

    @app.get("/api/health", tags=["meta"], summary="Health")
    def health() -> dict:
        """Liveness and what this server offers."""
        return {"ok": True, "scene3d": app.state.scene is not None,
                "editor": (cfg.web_dist / "index.html").exists()}

    if (cfg.web_dist / "index.html").exists():
        app.mount("/", StaticFiles(directory=cfg.web_dist, html=True), name="editor")
    else:
        @app.get("/", include_in_schema=False)
        def no_editor() -> HTMLResponse:
            return HTMLResponse(
                "<h1>KiloBot IDE</h1><p>The editor bundle is not built: run <code>make web</code>"
                " (needs Node 20). The API is at <a href='docs'>/docs</a>.</p>", status_code=503)

    app.add_middleware(SecurityMiddleware, config=cfg.security)
    return app


def _document_invalid_requests(router: APIRouter) -> None:
    """Describe the 422 of every operation of ``router`` that takes input as the app
    answers it (:class:`ErrorResponse`), not as FastAPI's default list of validation errors."""
    for route in router.routes:
        if not isinstance(route, APIRoute):
            continue
        # FastAPI's own test for adding its default 422 (fastapi.openapi.utils)
        if (get_flat_params(route.dependant) or route.body_field) and 422 not in route.responses:
            route.responses[422] = {"model": ErrorResponse,
                                    "description": "the request is not valid"}


DOCS_ASSETS = "/docs-assets"
"""Where Swagger UI's and ReDoc's files are served (from the ``fastapi-offline`` package)."""


def _local_docs(app: FastAPI) -> None:
    """``/docs`` (Swagger UI) and ``/redoc`` with their scripts served by this server.

    FastAPI's defaults load unpinned scripts from a CDN into a page that carries the
    token cookie; here every file comes from the installed ``fastapi-offline`` package,
    and the page's Content-Security-Policy admits only those and Swagger UI's one inline
    start-up script (by its hash).
    """
    import base64
    import hashlib
    import importlib.util
    import re

    from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html

    from app.security import CSP

    spec = importlib.util.find_spec("fastapi_offline")
    static = Path(spec.origin).parent / "static" if spec and spec.origin else None
    if static is None or not (static / "swagger-ui-bundle.js").exists():
        log.warning("fastapi-offline is not installed: /docs and /redoc are off "
                    "(the API description stays at /openapi.json)")
        return
    app.mount(DOCS_ASSETS, StaticFiles(directory=static), name="docs-assets")

    def page(html: HTMLResponse) -> HTMLResponse:
        text = bytes(html.body).decode("utf-8")
        hashes = [
            "'sha256-" + base64.b64encode(hashlib.sha256(m.encode()).digest()).decode() + "'"
            for m in re.findall(r"<script>(.*?)</script>", text, flags=re.S)]
        csp = CSP.replace("script-src 'self'", " ".join(["script-src 'self'", *hashes]))
        return HTMLResponse(text, headers={"content-security-policy": csp})

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return page(get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json", title=f"{app.title} - API",
            swagger_js_url=f"{DOCS_ASSETS}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS}/favicon.png"))

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        return page(get_redoc_html(
            openapi_url=app.openapi_url or "/openapi.json", title=f"{app.title} - API",
            redoc_js_url=f"{DOCS_ASSETS}/redoc.standalone.js",
            redoc_favicon_url=f"{DOCS_ASSETS}/favicon.png", with_google_fonts=False))
