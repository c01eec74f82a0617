"""The one place where "may this actor do this to that?" is asked (Datasette's model).

    permissions.allowed(actor, "dump.upload", Resource("board", 4101)) -> bool
    permissions.require(actor, "dump.upload", Resource("board", 4101))  # or raise Forbidden (403)

Every use case (backend/usecases/) calls `require` before it reads or changes anything. The
application's policy is `FleetPolicy` (docs/security.md): a person or an API token acts in the
fleets they are a member of, with their role there (viewer < operator < admin, `ROLE_ACTIONS`);
a resource of a fleet they are not a member of answers NotFound (404), not Forbidden, so ids
do not leak. A share link reads the one recording or dump it names. The command line, the
workers and the service itself run with the rights of whoever can open the data directory:
all of them. Tests inject `deny_all` to prove that every use case asks.
"""

from __future__ import annotations

import getpass
from collections.abc import Callable
from dataclasses import dataclass, field

from backend.errors import Forbidden, NotFound, Unauthorized

# Every action a use case asks about, so that a policy can be written against a closed list.
ACTIONS: dict[str, str] = {
    "service.health": "read the service's health and settings",
    "api.docs": "read the HTTP API's documentation (/docs)",
    "service.maintain": "remove the temporary files of uploads that died and prune old rejected uploads",
    "board.read": "list boards and read one, with its calibrations",
    "board.edit": "rename a board, change its notes or its event profile",
    "board.calibrate": "install a new calibration version (and reprocess the board's dumps)",
    "board.download_flash": "download a connected board's flash into the store",
    "board.calibration_wizard": "run, follow and cancel the guided calibration of a connected board",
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
    "account.sign_in": "sign in or out, and see who one is signed in as",
    "dump.delete": "remove a dump with its recordings, jobs and raw bytes",
    "dump.edit": "set a dump's own event profile (over its board's)",
    "fleet.read": "list the fleets one is a member of",
    "fleet.manage": "manage a fleet: add, change or remove its members, move a board into it",
    "user.manage": "add, remove or set the password of a user account",
    "token.manage": "make, list and revoke a fleet's API tokens",
    "share.create": "make a read-only share link for a recording or dump",
    "share.manage": "list and revoke a fleet's share links",
    "audit.read": "read a fleet's audit log",
}

ROLES = ("viewer", "operator", "admin")  # each can do what the one before it can
# What each role adds in its fleet (issue 10.1): viewer reads, exports and reports; operator
# uploads, runs live sessions and flash downloads, calibrates; admin edits boards, deletes
# dumps, manages members, tokens, share links, and reads the audit log.
ROLE_ACTIONS: dict[str, frozenset[str]] = {
    "viewer": frozenset(
        {"board.read", "dump.read", "recording.read", "job.read", "live.read", "viewer.open", "fleet.read"}
        | {"api.docs"}
    ),
    "operator": frozenset(
        {"dump.upload", "dump.reprocess", "live.control", "board.download_flash", "recording.record"}
        | {"board.calibrate", "board.calibration_wizard", "share.create", "event.review"}
    ),
    "admin": frozenset(
        {"board.edit", "dump.edit", "dump.delete", "fleet.manage", "token.manage", "share.manage", "audit.read"}
    ),
}
# Not given by any fleet role: the service's own work, and accounts of the whole installation.
TRUSTED_ONLY = frozenset({"service.maintain", "job.process", "user.manage"})
ANYONE = frozenset({"service.health", "account.sign_in"})
TRUSTED_KINDS = frozenset({"cli", "system", "worker"})
# Resource kinds that belong to a fleet: those of the store, a live session (its board's fleet,
# or its opener's before the board is known) and a 3D view (its recording's or live session's).
# The others (a serial port nobody uses, the service) need the role in some fleet.
FLEET_KINDS = frozenset({"board", "dump", "recording", "job", "fleet", "event", "live_session", "viewer"})
# A share link reads its recording (or dump) and opens its 3D view, nothing else.
SHARE_ACTIONS = frozenset({"recording.read", "dump.read", "viewer.open"})


def actions_of(role: str) -> frozenset[str]:
    """Everything a role may do in its fleet (its own actions and those of the roles below)."""
    out: frozenset[str] = frozenset()
    for r in ROLES[: ROLES.index(role) + 1]:
        out |= ROLE_ACTIONS[r]
    return out


@dataclass(frozen=True)
class Actor:
    """Who asks: `kind` is anonymous (a browser not signed in), user (signed in), token (an API
    token), share (a share link), cli (a person at the command line), worker or system (the
    service itself); `id` names them. `fleet_roles` are (fleet id, role) pairs; `shared` the
    (kind, id) pairs a share link reads."""

    id: str
    kind: str = "anonymous"
    roles: frozenset[str] = field(default_factory=frozenset)
    fleet_roles: tuple[tuple[int, str], ...] = ()
    shared: frozenset[tuple[str, int]] = frozenset()
    user_id: int | None = None

    @property
    def trusted(self) -> bool:
        """The command line, a worker or the service: whoever can open the data directory."""
        return self.kind in TRUSTED_KINDS

    def role_in(self, fleet_id: int) -> str | None:
        return dict(self.fleet_roles).get(fleet_id)

    def fleets_for(self, action: str) -> list[int]:
        """The fleets in which this actor's role allows `action`, lowest id first."""
        return sorted(f for f, role in self.fleet_roles if action in actions_of(role))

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


def stands_for_nothing(resource: Resource) -> Resource | None:
    return None


class FleetPolicy:
    """The roles of the actor in the fleet of the resource. `fleet_of(kind, id)` is the
    application's lookup (the store's, and the live sessions' in memory; None: no such resource,
    or a kind without a fleet). `stands_for(resource)` is the resource a 3D view shows (its
    recording, or its live session), so that a view is allowed exactly when what it shows is."""

    def __init__(
        self,
        fleet_of: Callable[[str, int | str], int | None],
        stands_for: Callable[[Resource], Resource | None] = stands_for_nothing,
    ):
        self.fleet_of = fleet_of
        self.stands_for = stands_for

    def _resolve(self, resource: Resource) -> Resource:
        if resource.kind == "viewer" and resource.id is not None:
            return self.stands_for(resource) or resource
        return resource

    def __call__(self, actor: Actor, action: str, resource: Resource) -> bool:
        if action in ANYONE or actor.trusted:
            return True
        if action in TRUSTED_ONLY:
            return False
        resource = self._resolve(resource)
        if actor.kind == "share":
            # a list is filtered to what it shares (Permissions.fleets, usecases.recordings)
            listing = resource.id is None and resource.kind in FLEET_KINDS
            return action in SHARE_ACTIONS and (listing or self._shared(actor, resource))
        fleets = actor.fleets_for(action)
        if resource.id is None or resource.kind not in FLEET_KINDS:
            return bool(fleets)  # a collection (filtered by `fleets`) or a fleet-less resource
        fleet = self.fleet_of(resource.kind, resource.id)
        return bool(fleets) if fleet is None else fleet in fleets  # None: it does not exist (404 follows)

    def _shared(self, actor: Actor, resource: Resource) -> bool:
        try:
            return (resource.kind, int(resource.id)) in actor.shared
        except (TypeError, ValueError):
            return False

    def hides(self, actor: Actor, resource: Resource) -> bool:
        """Is the resource in a fleet the actor is no member of (or outside their share link)?
        Then it is answered as not found."""
        resource = self._resolve(resource)
        if actor.trusted or resource.id is None or resource.kind not in FLEET_KINDS:
            return False
        if actor.kind == "share":
            return not self._shared(actor, resource)
        fleet = self.fleet_of(resource.kind, resource.id)
        return fleet is not None and actor.role_in(fleet) is None


class Permissions:
    """The application's permission check, with its policy."""

    def __init__(self, policy: Policy = allow_all):
        self.policy = policy

    def allowed(self, actor: Actor, action: str, resource: Resource) -> bool:
        if action not in ACTIONS:
            raise ValueError(f"unknown action {action!r}; add it to backend.permissions.ACTIONS")
        return bool(self.policy(actor, action, resource))

    def require(self, actor: Actor, action: str, resource: Resource) -> None:
        """Return if allowed, else raise Forbidden (answered 403, or the CLI's exit code for it),
        or NotFound for a resource in a fleet the actor is no member of."""
        if not self.allowed(actor, action, resource):
            what = resource.kind if resource.id is None else f"{resource.kind} {resource.id}"
            if actor.kind == "anonymous":
                raise Unauthorized("sign in first (or send an API token)", action=action)
            hides = getattr(self.policy, "hides", None)
            if hides is not None and hides(actor, resource):
                raise NotFound(f"no {what}")
            raise Forbidden(f"{actor.id} may not {ACTIONS[action]} ({action} on {what})", action=action, resource=what)

    def fleets(self, actor: Actor, action: str) -> list[int] | None:
        """The fleets whose resources a list for `action` shows: None for all of them (a trusted
        actor, or a policy without fleets), else the actor's fleets where their role allows it."""
        if not isinstance(self.policy, FleetPolicy) or actor.trusted:
            return None
        if actor.kind == "share":
            return []
        return actor.fleets_for(action)

    def home_fleet(self, actor: Actor, action: str) -> int | None:
        """The fleet a new board or dump of this actor joins: their first fleet where `action`
        is allowed (None: the default fleet, for a trusted actor)."""
        fleets = self.fleets(actor, action)
        return fleets[0] if fleets else None
