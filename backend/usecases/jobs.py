"""Fusion jobs: list them, read one, follow their progress.

Workers are other processes, so progress reaches the API through the store; following
polls it every 50 ms (microseconds a query in SQLite's WAL) and hands on only changes.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

from backend.permissions import Actor, Resource
from backend.usecases.context import App

POLL_S = 0.05
FINAL = {"done", "failed"}


def list_jobs(app: App, actor: Actor, state: str | None = None, limit: int = 200) -> list[dict]:
    app.permissions.require(actor, "job.read", Resource("job"))
    return app.store.jobs.list(state, limit, fleet_ids=app.permissions.fleets(actor, "job.read"))


def get_job(app: App, actor: Actor, job_id: int) -> dict:
    app.permissions.require(actor, "job.read", Resource("job", job_id))
    return app.store.jobs.get(job_id)


def follow_jobs(app: App, actor: Actor, ids: list[int] | None = None) -> AsyncIterator[tuple[list[dict], bool]]:
    """(jobs that changed, all final?) once per poll, from now on: with `ids`, those jobs
    (their state at once, then every change) until all are done or failed; without, every
    job that changes. Asked before the first poll, so a refusal comes before any event."""
    app.permissions.require(actor, "job.read", Resource("job"))
    for job_id in ids or ():  # a job of another fleet is NotFound, like one that does not exist
        app.permissions.require(actor, "job.read", Resource("job", job_id))
    if ids is not None and len(ids) == 1:
        app.store.jobs.get(ids[0])  # one job that does not exist is NotFound, not an endless stream
    fleets = app.permissions.fleets(actor, "job.read")
    if ids is None and fleets is not None:  # every job that changes: those of the actor's fleets
        fleet_of = app.store.accounts.fleet_of
        return _follow(app, ids, lambda row: fleet_of("job", row["id"]) in fleets)
    return _follow(app, ids)


async def _follow(app: App, ids: list[int] | None, shown=lambda row: True) -> AsyncIterator[tuple[list[dict], bool]]:
    jobs = app.store.jobs
    seen: dict[int, tuple] = {}
    since = None
    while True:
        if ids is not None:
            rows = jobs.by_ids(ids)
        elif since is None:
            rows = jobs.active()
        else:
            rows = jobs.changed_since(since)
        changed = []
        for row in rows:
            since = max(since or row["updated_at"], row["updated_at"])
            if not shown(row):
                continue
            key = (row["state"], row["stage"], row["percent"], row["attempts"])
            if seen.get(row["id"]) != key:
                seen[row["id"]] = key
                changed.append(row)
        final = ids is not None and len(rows) == len(ids) and all(r["state"] in FINAL for r in rows)
        yield changed, final
        if final:
            return
        await asyncio.sleep(POLL_S)
