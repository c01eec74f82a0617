"""The web application: the API routers, the dashboard's static files, one origin.

    app = create_app(settings)             # or create_app(settings, policy=deny_all) in a test

It builds one `Application` (backend/application.py: settings, store, job queue, live
sessions, viewer hub, permission check) when it is created, hands it to every router
through one dependency (`backend.api.common.get_application`), and closes it when the
server stops. To add a router, import its module and add it to ROUTERS: a router that fails
to import fails the start.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import AsyncIterator

from fastapi import FastAPI, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match, Route

from backend.api import (
    accounts,
    boards,
    bursts,
    calibration_wizard,
    calibrations,
    docs,
    dumps,
    events,
    health,
    jobs,
    live,
    recordings,
    reports,
    trips,
    viewer,
)
from backend.api.headers import SecurityHeaders
from backend.api.origins import RequestGuard
from backend.api.schemas import add_message_schemas
from backend.api.static import DashboardFiles
from backend.application import Application
from backend.errors import ServiceError, disk_full_error, storage_full
from backend.permissions import Actor, Policy
from backend.settings import Settings
from backend.usecases import service

log = logging.getLogger("mrec.app")

ROUTERS = [
    health,
    accounts,
    boards,
    calibrations,
    dumps,
    bursts,
    trips,
    events,
    reports,
    recordings,
    jobs,
    viewer,
    live,
    docs,
    calibration_wizard,
]


def _answer_unrouted(app: FastAPI, routes: list) -> None:
    """/api and /viewer paths no route takes: 405 with the methods the path has (`Allow`), or
    404, both in the error shape. Without this the dashboard's static mount at / answered
    them, and every 405 said `Allow: GET, HEAD`, even for a POST-only path."""

    async def unrouted(request: Request):
        partial = [r for r in routes if isinstance(r, Route) and r.matches(request.scope)[0] is Match.PARTIAL]
        literal = [r for r in partial if r.path == request.url.path]  # /api/dumps/rejected, not /api/dumps/{dump_id}
        allowed = set()
        for route in literal or partial:
            allowed |= set(route.methods or ())
        if allowed:
            raise StarletteHTTPException(
                405,
                f"{request.method} is not allowed here; use {', '.join(sorted(allowed))}",
                headers={"Allow": ", ".join(sorted(allowed))},
            )
        raise StarletteHTTPException(404, f"no such endpoint: {request.url.path}")

    for prefix in ("/api", "/viewer", "/share"):
        app.add_api_route(
            f"{prefix}/{{rest:path}}", unrouted, methods=list(_METHODS), include_in_schema=False, name="unrouted"
        )
    # A literal path that a parameter route also matches (/api/dumps/rejected and DELETE
    # /api/dumps/{dump_id}): the methods only the parameter route has are 405 here, answered
    # before that route would try "rejected" as an id (422).
    for route in [r for r in routes if isinstance(r, Route) and "{" not in r.path]:
        shadowing = {
            m
            for r in routes
            if isinstance(r, Route) and "{" in r.path and r.path_regex.match(route.path)
            for m in r.methods or ()
        }
        extra = shadowing - set(route.methods or ()) - {"HEAD"}
        if extra:
            app.add_api_route(route.path, unrouted, methods=sorted(extra), include_in_schema=False, name="unrouted")
            app.router.routes.insert(0, app.router.routes.pop())


_METHODS = "GET HEAD POST PUT PATCH DELETE OPTIONS TRACE".split()


def create_app(settings: Settings, *, policy: Policy | None = None) -> FastAPI:
    application = Application(settings, policy=policy)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        try:
            cleaned = await run_in_threadpool(service.clean_up, application, Actor.system("api"))
        except ServiceError as exc:  # a policy that refuses it: the service still starts
            log.warning("start: no clean-up of stale uploads: %s", exc.message)
            cleaned = {}
        if any(cleaned.values()):
            log.info(
                "start: %s stale upload file(s) removed, %s rejected upload(s) pruned",
                cleaned["stale_uploads"],
                cleaned["rejected_pruned"],
            )
        try:
            yield
        finally:  # every board closed (stream stopped, recording finished), every viser server stopped
            await run_in_threadpool(application.close)

    app = FastAPI(
        title="mrec",
        summary="Flash dumps and live serial in; calibrated attitude, heading, altitude, airspeed and track out.",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,  # FastAPI's pages load Swagger UI and ReDoc from a CDN: ours is offline (api/docs.py)
        redoc_url=None,
    )
    app.state.application = application
    # Every request, WebSockets too: a Host we answer for, and a page of ours (docs/security.md);
    # then the security headers on every answer, refusals included (the last added runs first).
    app.add_middleware(RequestGuard, trusted_hosts=settings.trusted_hosts, allowed_origins=settings.allowed_origins)
    app.add_middleware(SecurityHeaders)

    @app.exception_handler(ServiceError)
    async def _service_error(request: Request, exc: ServiceError):
        return JSONResponse(exc.body(), status_code=exc.status)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException):
        code = {404: "not_found", 405: "method_not_allowed"}.get(exc.status_code, f"http_{exc.status_code}")
        return JSONResponse(
            {"error": {"code": code, "message": str(exc.detail)}},
            status_code=exc.status_code,
            headers=getattr(exc, "headers", None),
        )

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        errors = jsonable_encoder(exc.errors())
        words = "; ".join(f"{'.'.join(str(p) for p in e.get('loc', ()))}: {e.get('msg')}" for e in errors)
        return JSONResponse(
            {"error": {"code": "invalid_request", "message": words, "details": errors}}, status_code=422
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception):
        if storage_full(exc):  # the disk, not the request: 507 with a sentence, never a 500
            log.error("disk full on %s %s: %s", request.method, request.url.path, exc)
            error = disk_full_error()
            return JSONResponse(error.body(), status_code=error.status)
        log.exception("unexpected error on %s %s", request.method, request.url.path)
        return JSONResponse(
            {"error": {"code": "internal", "message": f"unexpected server error: {type(exc).__name__}"}},
            status_code=500,
        )

    for module in ROUTERS:
        app.include_router(module.router)
    _answer_unrouted(app, [route for module in ROUTERS for route in module.router.routes])

    def openapi() -> dict:
        if app.openapi_schema is None:
            app.openapi_schema = add_message_schemas(
                get_openapi(title=app.title, version=app.version, summary=app.summary, routes=app.routes)
            )
        return app.openapi_schema

    app.openapi = openapi

    # Last, so every /api route wins: the page at /, its files cached by release (backend/api/static.py).
    app.mount("/", DashboardFiles(settings.frontend_dir), name="frontend")
    return app
