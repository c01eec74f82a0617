"""The running application: one object that owns what every part of one process shares.

    app = Application(settings)            # the store opened and migrated, nothing started
    usecases.dumps.list_dumps(app, actor)  # every use case takes it first
    app.close()                            # live sessions, 3D views and the store, in that order

`create_app` (backend/app.py) builds one for the HTTP server and hands it to every router
through one dependency; the CLI commands, the worker and the demo build their own. Live
sessions and viewer sessions start threads and servers only when a board is connected or
a view opened, so an application in a worker or a CLI command costs the store alone.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from backend.live.manager import LiveManager
from backend.live.services import LiveServices
from backend.permissions import FleetPolicy, Permissions, Policy, Resource
from backend.settings import Settings
from backend.store import JobQueue, SqliteStore, Store
from backend.viewer.sessions import ViewerHub


class Application:
    def __init__(
        self,
        settings: Settings,
        *,
        policy: Policy | None = None,
        store: Store | None = None,
        link_factory: Callable[[str], Any] | None = None,
    ):
        """`policy`: FleetPolicy on this store's fleets and roles unless a test gives another."""
        self.settings = settings
        self.store: Store = store if store is not None else SqliteStore(settings)
        self.permissions = Permissions(policy if policy is not None else FleetPolicy(self.fleet_of, self.shown_by_view))
        self.viewer_hub = ViewerHub()
        self.live = LiveManager(LiveServices(self), link_factory=link_factory)

    def fleet_of(self, kind: str, resource_id: int | str) -> int | None:
        """The fleet of a resource: a live session's from the session (in memory), a 3D view's
        from what it shows, the rest from the store. None: no such resource."""
        if kind == "live_session":
            return self.live.fleet_of(str(resource_id))
        if kind == "viewer":
            shown = self.shown_by_view(Resource("viewer", resource_id))
            return None if shown is None else self.fleet_of(shown.kind, shown.id)
        return self.store.accounts.fleet_of(kind, resource_id)

    def shown_by_view(self, view: Resource) -> Resource | None:
        """What an open 3D view shows (its recording, or its live session); None if no such view."""
        try:
            owner = self.viewer_hub.get(str(view.id), touch=False).owner
        except KeyError:
            return None
        return None if owner is None else Resource(*owner)

    @property
    def jobs(self) -> JobQueue:
        """The fusion job queue (in the store: the API, the workers and `mrec ingest` share it)."""
        return self.store.jobs

    def close(self) -> None:
        """Close every live session (stream stopped, recording finished), every 3D view, the store."""
        try:
            self.live.close_all()
        finally:
            try:
                self.viewer_hub.close_all()
            finally:
                self.store.close()
