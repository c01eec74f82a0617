"""The one place where "may this actor do this to that?" is asked (Datasette's model).

    permissions.allowed(actor, "dump.upload", Resource("board", 4101)) -> bool
    permissions.require(actor, "dump.upload", Resource("board", 4101))  # or raise Forbidden (403)

Every use case (backend/usecases/) calls `require` before it reads or changes anything. The
policy answers yes for now: there are no accounts yet, and the service binds 127.0.0.1. The
accounts issue replaces `allow_all` with a policy that reads the actor's roles; nothing else
changes. Tests inject `deny_all` to prove that every use case asks.
"""

from __future__ import annotations

import getpass
from collections.abc import Callable
from dataclasses import dataclass, field

from backend.errors import Forbidden

# Every action a use case asks about, so that a policy can be written against a closed list.
ACTIONS: dict[str, str] = {
    "service.health": "read the service's health and settings",
    "service.maintain": "remove the temporary files of uploads that died and prune old rejected uploads",
    "board.read": "list boards and read one, with its calibrations",
    "board.edit": "rename a board, change its notes or its event profile",
    "board.calibrate": "install a new calibration version (and reprocess the board's dumps)",
    "board.download_flash": "download a connected board's flash into the store",
    "dump.upload": "store a flash dump (upload, `mrec ingest`, a flash download)",
    "dump.read": "list dumps, read one, its jobs and its raw bytes; list rejected uploads",
    "dump.reprocess": "queue a dump's fusion again",
    "job.read": "list jobs, read one, follow their progress",
    "job.process": "claim a fusion job and write its results (a worker)",
    "recording.read": "list recordings, read one, its series, track and exports",
    "event.review": "mark a trip's event as reviewed and write its note",
    "recording.record": "store a live session as a recording",
    "live.read": "list serial ports and live sessions, watch their messages",
    "live.control": "connect or disconnect a board, start or stop its stream",
    "viewer.open": "open, move and close a 3D view of a recording",
}


@dataclass(frozen=True)
class Actor:
    """Who asks: `kind` is anonymous (a browser, until there are accounts), cli (a person at the
    command line), worker or system (the service itself); `id` names them."""

    id: str
    kind: str = "anonymous"
    roles: frozenset[str] = field(default_factory=frozenset)

    @classmethod
    def anonymous(cls) -> Actor:
        return cls(id="anonymous", kind="anonymous")

    @classmethod
    def cli(cls) -> Actor:
        try:
            user = getpass.getuser()
        except (KeyError, OSError):  # no name for this uid (a container)
            user = "unknown"
        return cls(id=f"cli:{user}", kind="cli")

    @classmethod
    def system(cls, name: str) -> Actor:
        return cls(id=name, kind="system")


@dataclass(frozen=True)
class Resource:
    """What the action is about: a kind (board, dump, recording, job, live_session, viewer,
    service) and its id, or None for the whole collection."""

    kind: str
    id: int | str | None = None


Policy = Callable[[Actor, str, Resource], bool]


def allow_all(actor: Actor, action: str, resource: Resource) -> bool:
    return True


def deny_all(actor: Actor, action: str, resource: Resource) -> bool:
    return False


class Permissions:
    """The application's permission check, with its policy."""

    def __init__(self, policy: Policy = allow_all):
        self.policy = policy

    def allowed(self, actor: Actor, action: str, resource: Resource) -> bool:
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; add it to backend.permissions.ACTIONS")
        return bool(self.policy(actor, action, resource))

    def require(self, actor: Actor, action: str, resource: Resource) -> None:
        """Return if allowed, else raise Forbidden (answered 403, or the CLI's exit code for it)."""
        if not self.allowed(actor, action, resource):
            what = resource.kind if resource.id is None else f"{resource.kind} {resource.id}"
            raise Forbidden(f"{actor.id} may not {ACTIONS[action]} ({action} on {what})", action=action, resource=what)
