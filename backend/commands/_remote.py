"""`mrec ingest --server URL --token T FILE...`: upload dumps to a remote mrec over HTTP (an
ingest station's path), with the same messages and exit codes as a local ingest."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from backend.exits import EXIT_BAD_INPUT, EXIT_DENIED, EXIT_IO, EXIT_NOT_FOUND

POLL_S = 0.5
TIMEOUT_S = 600.0


def _error(message: str) -> None:
    typer.echo(f"mrec: error: {message}", err=True)


def _message(response) -> str:
    try:
        return response.json()["error"]["message"]
    except (ValueError, KeyError, TypeError):
        return f"{response.status_code} {response.reason_phrase}"


def upload_files(server: str, token: str, files: list[Path], wait: bool) -> int:
    """Upload each file (POST /api/dumps with the token); with `wait`, follow each job until it
    is done or failed. The exit code: 0, 3 (a file is no dump or its fusion failed), 4 (no such
    file), 5 (the server cannot be reached), 7 (the token is refused)."""
    import httpx

    code = 0
    jobs: dict[int, str] = {}
    headers = {"Authorization": f"Bearer {token}"}
    try:
        with httpx.Client(base_url=server.rstrip("/"), headers=headers, timeout=120) as client:
            for path in files:
                if not path.is_file():
                    _error(f"{path}: {'is a directory' if path.is_dir() else 'no such file'}")
                    code = code or (EXIT_BAD_INPUT if path.is_dir() else EXIT_NOT_FOUND)
                    continue
                with open(path, "rb") as f:
                    r = client.post("/api/dumps", files={"file": (path.name, f, "application/octet-stream")})
                if r.status_code in (401, 403):
                    _error(f"{server}: {_message(r)}")
                    return EXIT_DENIED
                if r.status_code not in (200, 201):
                    _error(f"{path.name}: rejected: {_message(r)}")
                    code = code or (EXIT_BAD_INPUT if r.status_code in (400, 413, 422) else EXIT_IO)
                    continue
                body = r.json()
                if body["duplicate"]:
                    typer.echo(f"{path.name}: already stored as dump {body['dump']['id']}", err=True)
                lost = (body.get("salvage") or {}).get("lost")
                if lost:
                    typer.echo(f"{path.name}: salvaged; lost: {'; '.join(lost)}", err=True)
                jobs[body["job"]["id"]] = path.name
            for job_id, name in jobs.items():
                if not wait:
                    typer.echo(f"{name}: queued as job {job_id} on {server}")
                    continue
                job = _follow(client, job_id)
                if job["state"] == "done":
                    typer.echo(f"{name}: fused ({job_id})")
                else:
                    _error(f"{name}: fusion {job['state']}: {job.get('error') or 'did not finish'}")
                    code = code or EXIT_BAD_INPUT
    except httpx.HTTPError as exc:
        _error(f"{server}: {exc}")
        return EXIT_IO
    return code


def _follow(client, job_id: int) -> dict:
    deadline = time.monotonic() + TIMEOUT_S
    while True:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in ("done", "failed") or time.monotonic() > deadline:
            return job
        time.sleep(POLL_S)
