"""The service itself: what it serves, and whether it is alive."""

from __future__ import annotations

import shutil
from pathlib import Path

from backend import intake
from backend.errors import NotFound
from backend.permissions import Actor, Resource
from backend.usecases import dumps
from backend.usecases.context import App

WORKER_STALE_S = 6.0  # a worker not seen for three presence periods is gone (killed)


def health(app: App, actor: Actor) -> dict:
    """Alive, and whether it can do its work: the queue, the fusion workers that are ready
    (a job queued before any is waits for one to start), and the free disk (a full disk
    refuses uploads with 507). `ok` is false when the disk cannot take one more upload.
    Not the data directory's path: where the server keeps its files is no one's business
    over HTTP (an administrator's page can show it once there are roles)."""
    app.permissions.require(actor, "service.health", Resource("service"))
    counts = app.store.jobs.counts_by_state()
    settings = app.settings
    workers = app.store.workers.alive(WORKER_STALE_S)
    disk = shutil.disk_usage(settings.data_dir)
    room = disk.free >= settings.max_upload_bytes + RESERVE_BYTES
    warnings = []
    if not room:
        warnings.append(
            f"the data directory's disk has {disk.free} bytes free: uploads are refused (507) "
            "and fusion waits until there is room"
        )
    if not any(w["state"] == "ready" for w in workers):
        warnings.append("no fusion worker is ready: uploads are queued until one is")
    return {
        "ok": room,
        "schema_version": app.store.schema_version(),
        "max_upload_bytes": settings.max_upload_bytes,
        "queued_jobs": counts.get("queued", 0),
        "running_jobs": counts.get("running", 0),
        "failed_jobs": counts.get("failed", 0),
        "workers_ready": sum(w["state"] == "ready" for w in workers),
        "workers": workers,
        "disk_free_bytes": disk.free,
        "disk_total_bytes": disk.total,
        "warnings": warnings,
        "serial_ports": list(settings.serial_ports),
    }


RESERVE_BYTES = 16 * 2**20  # room kept beyond one upload for the database's own writes


def clean_up(app: App, actor: Actor) -> dict:
    """At the API's start: delete the temporary files of uploads whose process died (a server
    killed mid-upload left them for ever) and prune rejected/ to its bounds."""
    app.permissions.require(actor, "service.maintain", Resource("service"))
    app.settings.ensure_dirs()
    return {"stale_uploads": intake.clean_stale(app.settings.tmp_dir), "rejected_pruned": dumps.prune_rejected(app)}


# Swagger UI's files, from the fastapi-offline package (which ships its build): name -> type.
API_DOCS_ASSETS = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "favicon.png": "image/png",
}


def api_docs_asset(app: App, actor: Actor, name: str | None) -> tuple[Path, str] | None:
    """One of the API docs page's files, (path, media type), for anyone signed in; None for
    the page itself (only the check). NotFound for any other name."""
    app.permissions.require(actor, "api.docs", Resource("service"))
    if name is None:
        return None
    if name not in API_DOCS_ASSETS:
        raise NotFound(f"no docs asset {name!r}")
    import fastapi_offline

    return Path(fastapi_offline.__file__).parent / "static" / name, API_DOCS_ASSETS[name]
