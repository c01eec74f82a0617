"""The HTTP API's documentation, offline and under the Content-Security-Policy.

- `GET /docs`: Swagger UI on /openapi.json, for a signed-in user (or an API token).
- `GET /docs/assets/{name}`: Swagger UI's script, style sheet and icon.

FastAPI's own /docs loads Swagger UI from a CDN and starts it with an inline script, both of
which the dashboard's policy refuses (docs/security.md). Here the files come from the
fastapi-offline package, which ships Swagger UI's build, and the page starts it with our own
script file (frontend/js/api-docs.js), so the page runs under the same policy as the dashboard.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse

from backend.api.common import ERRORS, App, Caller
from backend.usecases import service

router = APIRouter(tags=["docs"], responses={401: ERRORS[401], 403: ERRORS[403], 404: ERRORS[404]})

_PAGE = """<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>mrec API</title>
<link rel="icon" type="image/png" href="/docs/assets/favicon.png">
<link rel="stylesheet" href="/docs/assets/swagger-ui.css">
</head>
<body>
<div id="swagger-ui" data-openapi-url="/openapi.json"></div>
<script src="/docs/assets/swagger-ui-bundle.js"></script>
<script src="/js/api-docs.js"></script>
</body>
</html>
"""


@router.get("/docs", response_class=HTMLResponse, include_in_schema=False)
def api_docs(app: App, actor: Caller) -> HTMLResponse:
    service.api_docs_asset(app, actor, None)  # the permission check: signed in
    return HTMLResponse(_PAGE)


@router.get("/docs/assets/{name}", response_class=FileResponse, include_in_schema=False)
def api_docs_asset(name: str, app: App, actor: Caller) -> FileResponse:
    path, media_type = service.api_docs_asset(app, actor, name)
    return FileResponse(path, media_type=media_type)
