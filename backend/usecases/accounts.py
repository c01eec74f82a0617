"""Accounts: sign in and out, users, fleets and members, API tokens, share links, the audit log.

Secrets (a session's cookie, an API token, a share link, a one-time sign-in link) are 32
random bytes from `secrets`, shown once; the store keeps only their SHA-256, which is safe
for secrets of that entropy (no dictionary to try). Passwords are hashed with Argon2id
(argon2-cffi, RFC 9106's parameters), never kept. Failed sign-ins are counted per account
and per client address in the store, so a guesser is slowed down across restarts.
"""

from __future__ import annotations

import hashlib
import secrets
import time

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

from backend.errors import BadRequest, Conflict, NotFound, TooManyRequests, Unauthorized
from backend.permissions import ROLES, Actor, Resource, actions_of
from backend.times import ms_to_iso
from backend.usecases.context import App

MAX_CALIBRATION_INTERVAL_DAYS = 3650.0  # ten years: past that nothing is ever due

TOKEN_PREFIX = "mrec_"  # an API token starts with this, so a leaked one is easy to search for
SIGN_IN_LINK_S = 24 * 3600.0  # a one-time sign-in link (the demo's) works this long
# Rate limits of failed sign-ins within WINDOW_S: an account locks for the rest of the window
# after ACCOUNT_FAILURES, a client address after ADDRESS_FAILURES (many accounts tried).
WINDOW_S = 15 * 60.0
ACCOUNT_FAILURES = 5
ADDRESS_FAILURES = 20
PASSWORD_MIN = 8
SHARE_MAX_S = 365 * 86_400.0

_hasher = PasswordHasher()  # Argon2id, t=3, m=64 MiB, p=4 (RFC 9106's second recommendation)
_DUMMY_HASH = _hasher.hash("not a password: for the timing of unknown names")


def new_secret() -> str:
    return secrets.token_urlsafe(32)


def digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def record(app: App, by: Actor, action: str, *, fleet_id: int | None, target: str = "", **detail) -> None:
    """An entry in the audit log, written by the use case that did it (an upload, a calibration
    installed, a member changed, a dump deleted...). Not a use case: its caller asked the check."""
    app.store.accounts.audit(by.id, action, fleet_id=fleet_id, target=target, detail=detail)


# --- who is asking --------------------------------------------------------------------------


def actor_of_user(app: App, user: dict, kind: str = "user") -> Actor:
    roles = app.store.accounts.roles_of(user["id"])
    return Actor(
        id=f"user:{user['name']}", kind=kind, fleet_roles=tuple(sorted(roles.items())), user_id=int(user["id"])
    )


def actor_of_session(app: App, secret: str) -> Actor | None:
    """The signed-in user of a session cookie, or None (unknown, expired or signed out)."""
    user = app.store.accounts.session_user(digest(secret))
    return None if user is None else actor_of_user(app, user)


def actor_of_token(app: App, token: str) -> Actor | None:
    """The actor of an API token (`Authorization: Bearer mrec_...`): its fleet with its role."""
    if not token.startswith(TOKEN_PREFIX):
        return None
    row = app.store.accounts.use_token(digest(token[len(TOKEN_PREFIX) :]))
    if row is None:
        return None
    return Actor(id=f"token:{row['id']}:{row['name']}", kind="token", fleet_roles=((row["fleet_id"], row["role"]),))


def actor_of_share(app: App, secret: str) -> Actor | None:
    """The reader of a share link: its recording, or its dump and the dump's recordings."""
    share = app.store.accounts.find_share(digest(secret))
    if share is None:
        return None
    shared = {(share["kind"], int(share["target_id"]))}
    if share["kind"] == "dump":
        try:
            shared |= {("recording", int(r)) for r in app.store.dumps.get(share["target_id"])["recording_ids"]}
        except NotFound:
            return None
    return Actor(id=f"share:{share['id']}", kind="share", shared=frozenset(shared))


# --- signing in and out ---------------------------------------------------------------------


def _check_rate(app: App, keys: list[str]) -> None:
    now = time.time()
    for key, limit in zip(keys, (ACCOUNT_FAILURES, ADDRESS_FAILURES), strict=False):
        failures = app.store.accounts.sign_in_failures(key, now - WINDOW_S)
        if len(failures) >= limit:
            wait_s = max(1, int(failures[-limit] + WINDOW_S - now) + 1)
            raise TooManyRequests(
                f"too many failed sign-ins; try again in {wait_s // 60 + 1} minute(s)", retry_after_s=wait_s
            )


def sign_in(app: App, actor: Actor, name: str, password: str, *, client: str) -> tuple[str, dict]:
    """A new session for the user with this name and password: (its secret, the user). Wrong
    names and passwords answer the same, in the same time; too many failures are refused."""
    app.permissions.require(actor, "account.sign_in", Resource("session"))
    keys = [f"user:{name.casefold()}", f"client:{client}"]
    _check_rate(app, keys)
    user = app.store.accounts.find_user(name)
    try:
        if user is None or not user["password_hash"]:
            _hasher.verify(_DUMMY_HASH, password + "\n")  # the same time as a real check; never matches
            raise VerificationError("no such user, or no password")
        _hasher.verify(user["password_hash"], password)
    except (VerificationError, InvalidHashError):
        app.store.accounts.add_sign_in_failure(keys)
        raise Unauthorized("wrong name or password", code="bad_credentials") from None
    app.store.accounts.clear_sign_in_failures(keys[0])
    if _hasher.check_needs_rehash(user["password_hash"]):
        app.store.accounts.set_password_hash(user["id"], _hasher.hash(password), keep_sessions=True)
    secret = new_secret()
    app.store.accounts.add_session(digest(secret), user["id"], app.settings.session_days * 86_400)
    return secret, user


def redeem_sign_in_link(app: App, actor: Actor, link_secret: str) -> tuple[str, dict]:
    """A one-time sign-in link (the demo's, `mrec users link`) exchanged for a session."""
    app.permissions.require(actor, "account.sign_in", Resource("session"))
    user = app.store.accounts.session_user(digest(link_secret), one_time=True)
    if user is None:
        raise Unauthorized("this sign-in link was used already or has expired", code="bad_credentials")
    secret = new_secret()
    app.store.accounts.add_session(digest(secret), user["id"], app.settings.session_days * 86_400)
    return secret, user


def sign_out(app: App, actor: Actor, secret: str) -> None:
    app.permissions.require(actor, "account.sign_in", Resource("session"))
    app.store.accounts.end_session(digest(secret))


def whoami(app: App, actor: Actor) -> dict:
    """Who is signed in and with which role in which fleet (the dashboard's shell shows it)."""
    app.permissions.require(actor, "account.sign_in", Resource("session"))
    fleets = {f["id"]: f["name"] for f in app.store.accounts.fleets([f for f, _ in actor.fleet_roles])}
    return {
        "kind": actor.kind,
        "name": actor.id.split(":", 1)[-1] if actor.kind == "user" else actor.id,
        "fleets": [
            {"id": f, "name": fleets.get(f, str(f)), "role": role, "actions": sorted(actions_of(role))}
            for f, role in actor.fleet_roles
        ],
        "shared": sorted({"kind": k, "id": i} for k, i in actor.shared) if actor.shared else [],
    }


# --- users, fleets, members -----------------------------------------------------------------


def _check_password(password: str) -> None:
    if len(password) < PASSWORD_MIN:
        raise BadRequest(f"a password has at least {PASSWORD_MIN} characters", code="weak_password")


def add_user(app: App, actor: Actor, name: str, password: str | None) -> dict:
    """A new account; without a password it signs in only by a one-time link."""
    app.permissions.require(actor, "user.manage", Resource("user"))
    if password is not None:
        _check_password(password)
    user = app.store.accounts.add_user(name, _hasher.hash(password) if password is not None else "")
    record(app, actor, "user.add", fleet_id=None, target=f"user {name}")
    return _public_user(app, user)


def list_users(app: App, actor: Actor) -> list[dict]:
    app.permissions.require(actor, "user.manage", Resource("user"))
    return [_public_user(app, u) for u in app.store.accounts.users()]


def set_password(app: App, actor: Actor, name: str, password: str) -> dict:
    """A new password for the user; their sessions end."""
    app.permissions.require(actor, "user.manage", Resource("user", name))
    _check_password(password)
    user = _user(app, name)
    app.store.accounts.set_password_hash(user["id"], _hasher.hash(password))
    record(app, actor, "user.passwd", fleet_id=None, target=f"user {name}")
    return _public_user(app, user)


def remove_user(app: App, actor: Actor, name: str) -> None:
    app.permissions.require(actor, "user.manage", Resource("user", name))
    user = _user(app, name)
    app.store.accounts.remove_user(user["id"])
    record(app, actor, "user.remove", fleet_id=None, target=f"user {name}")


def sign_in_link(app: App, actor: Actor, name: str) -> str:
    """A one-time secret that signs the user in (Jupyter's model): /api/session/link/SECRET."""
    app.permissions.require(actor, "user.manage", Resource("user", name))
    user = _user(app, name)
    secret = new_secret()
    app.store.accounts.add_session(digest(secret), user["id"], SIGN_IN_LINK_S, one_time=True)
    return secret


def open_session(app: App, actor: Actor, name: str) -> str:
    """A session for the user without their password (the command line's and the test kits'
    right on their own data directory): its cookie secret."""
    app.permissions.require(actor, "user.manage", Resource("user", name))
    user = _user(app, name)
    secret = new_secret()
    app.store.accounts.add_session(digest(secret), user["id"], app.settings.session_days * 86_400)
    return secret


def ensure_admin(app: App, actor: Actor, name: str, fleet_id: int = 1) -> dict:
    """The user `name`, created without a password when missing, an admin of the fleet (the
    demo's and the test kits' first user)."""
    app.permissions.require(actor, "user.manage", Resource("user", name))
    user = app.store.accounts.find_user(name)
    if user is None:
        user = app.store.accounts.add_user(name, "")
        record(app, actor, "user.add", fleet_id=None, target=f"user {name}")
    if app.store.accounts.roles_of(user["id"]).get(fleet_id) != "admin":
        app.store.accounts.set_member(fleet_id, user["id"], "admin")
        record(app, actor, "member.set", fleet_id=fleet_id, target=f"user {name}", role="admin")
    return _public_user(app, user)


def _user(app: App, name: str) -> dict:
    user = app.store.accounts.find_user(name)
    if user is None:
        raise NotFound(f"no user named {name!r}")
    return user


def _public_user(app: App, user: dict) -> dict:
    roles = app.store.accounts.roles_of(user["id"])
    names = {f["id"]: f["name"] for f in app.store.accounts.fleets(list(roles))}
    return {
        "id": user["id"],
        "name": user["name"],
        "created_at": user["created_at"],
        "has_password": bool(user["password_hash"]),
        "fleets": [{"id": f, "name": names.get(f, str(f)), "role": r} for f, r in sorted(roles.items())],
    }


def create_fleet(app: App, actor: Actor, name: str) -> dict:
    app.permissions.require(actor, "user.manage", Resource("fleet"))
    fleet = app.store.accounts.create_fleet(name)
    record(app, actor, "fleet.create", fleet_id=fleet["id"], target=f"fleet {name}")
    return fleet


def fleet_by_name(app: App, actor: Actor, name: str) -> dict:
    app.permissions.require(actor, "fleet.read", Resource("fleet"))
    fleet = app.store.accounts.find_fleet(name)
    if fleet is None or not _sees(app, actor, "fleet.read", fleet["id"]):
        raise NotFound(f"no fleet named {name!r}")
    return fleet


def _sees(app: App, actor: Actor, action: str, fleet_id: int) -> bool:
    fleets = app.permissions.fleets(actor, action)
    return fleets is None or fleet_id in fleets


def list_fleets(app: App, actor: Actor) -> list[dict]:
    """The fleets the actor is a member of, each with their role there."""
    app.permissions.require(actor, "fleet.read", Resource("fleet"))
    rows = app.store.accounts.fleets(app.permissions.fleets(actor, "fleet.read"))
    return [_fleet_out(app, f, "admin" if actor.trusted else actor.role_in(f["id"])) for f in rows]


def _fleet_out(app: App, fleet: dict, role: str | None) -> dict:
    own = fleet.get("calibration_interval_days")
    default = float(app.settings.calibration_interval_days)
    return {
        **fleet,
        "role": role,
        "calibration_interval_days": default if own is None else float(own),
        "calibration_interval_set": own is not None,
    }


def set_fleet_calibration_interval(app: App, actor: Actor, fleet_id: int, interval_days: float | None) -> dict:
    """A fleet's own calibration interval (None: back to the service's); its boards are due
    that long after their calibration was installed."""
    app.permissions.require(actor, "fleet.manage", Resource("fleet", fleet_id))
    app.store.accounts.get_fleet(fleet_id)
    if interval_days is not None and not 1 <= float(interval_days) <= MAX_CALIBRATION_INTERVAL_DAYS:
        raise BadRequest(
            f"a calibration interval is 1 to {MAX_CALIBRATION_INTERVAL_DAYS:g} days, not {interval_days:g}",
            code="bad_interval",
        )
    app.store.accounts.set_fleet_calibration_interval(fleet_id, interval_days)
    record(app, actor, "fleet.calibration_interval", fleet_id=fleet_id, interval_days=interval_days)
    (row,) = app.store.accounts.fleets([fleet_id])
    return _fleet_out(app, row, "admin" if actor.trusted else actor.role_in(fleet_id))


def list_members(app: App, actor: Actor, fleet_id: int) -> list[dict]:
    app.permissions.require(actor, "fleet.manage", Resource("fleet", fleet_id))
    app.store.accounts.get_fleet(fleet_id)
    return app.store.accounts.members(fleet_id)


def set_member(app: App, actor: Actor, fleet_id: int, user_name: str, role: str | None) -> list[dict]:
    """Give a user a role in the fleet (or take them out of it with None): its members."""
    app.permissions.require(actor, "fleet.manage", Resource("fleet", fleet_id))
    if role is not None and role not in ROLES:
        raise BadRequest(f"no role {role!r}; one of {', '.join(ROLES)}", code="bad_role")
    app.store.accounts.get_fleet(fleet_id)
    user = _user(app, user_name)
    with app.store.transaction():
        app.store.accounts.set_member(fleet_id, user["id"], role)
        if not any(m["role"] == "admin" for m in app.store.accounts.members(fleet_id)) and not actor.trusted:
            raise Conflict("a fleet keeps at least one admin", code="last_admin")
    record(
        app, actor, "member.set" if role else "member.remove", fleet_id=fleet_id, target=f"user {user_name}", role=role
    )
    return app.store.accounts.members(fleet_id)


def move_board(app: App, actor: Actor, serial: int, fleet_id: int) -> dict:
    """The board and its dumps into another fleet (an admin of both)."""
    app.permissions.require(actor, "fleet.manage", Resource("board", serial))
    app.permissions.require(actor, "fleet.manage", Resource("fleet", fleet_id))
    app.store.boards.get(serial)
    app.store.accounts.get_fleet(fleet_id)
    app.store.accounts.move_board(serial, fleet_id)
    record(app, actor, "board.move", fleet_id=fleet_id, target=f"board {serial}")
    return app.store.boards.get(serial)


# --- API tokens ---------------------------------------------------------------------------


def create_token(app: App, actor: Actor, fleet_id: int, name: str, role: str) -> tuple[str, dict]:
    """A new API token for scripts and ingest stations, with a role in one fleet: (the token,
    shown this once, its row). Nobody gives a token more than their own role."""
    app.permissions.require(actor, "token.manage", Resource("fleet", fleet_id))
    if role not in ROLES:
        raise BadRequest(f"no role {role!r}; one of {', '.join(ROLES)}", code="bad_role")
    app.store.accounts.get_fleet(fleet_id)
    mine = "admin" if actor.trusted else actor.role_in(fleet_id)
    if mine is None or not actions_of(role) <= actions_of(mine):
        raise BadRequest(f"a token cannot have more rights than its maker ({mine})", code="bad_role")
    secret = new_secret()
    row = app.store.accounts.add_token(digest(secret), name, fleet_id, role, actor.id)
    record(app, actor, "token.create", fleet_id=fleet_id, target=f"token {row['id']}", name=name, role=role)
    return TOKEN_PREFIX + secret, row


def list_tokens(app: App, actor: Actor) -> list[dict]:
    app.permissions.require(actor, "token.manage", Resource("api_token"))
    return app.store.accounts.tokens(app.permissions.fleets(actor, "token.manage"))


def revoke_token(app: App, actor: Actor, token_id: int) -> dict:
    app.permissions.require(actor, "token.manage", Resource("api_token"))
    row = app.store.accounts.get_token(token_id)
    if not _sees(app, actor, "token.manage", row["fleet_id"]):
        raise NotFound(f"no API token {token_id}")
    row = app.store.accounts.revoke_token(token_id)
    record(app, actor, "token.revoke", fleet_id=row["fleet_id"], target=f"token {token_id}", name=row["name"])
    return row


# --- share links ----------------------------------------------------------------------------


def create_share(app: App, actor: Actor, kind: str, target_id: int, expires_in_s: float) -> tuple[str, dict]:
    """A read-only link to one recording or one dump (a trip), valid for `expires_in_s`:
    (its secret, shown this once, its row)."""
    if kind not in ("recording", "dump"):
        raise BadRequest("a share link is for a recording or a dump", code="bad_share")
    app.permissions.require(actor, "share.create", Resource(kind, target_id))
    if not 60 <= expires_in_s <= SHARE_MAX_S:
        raise BadRequest("a share link lasts from a minute to a year", code="bad_share")
    fleet_id = app.store.accounts.fleet_of(kind, target_id)
    if fleet_id is None:
        raise NotFound(f"no {kind} {target_id}")
    secret = new_secret()
    row = app.store.accounts.add_share(digest(secret), kind, target_id, fleet_id, actor.id, time.time() + expires_in_s)
    record(app, actor, "share.create", fleet_id=fleet_id, target=f"{kind} {target_id}", share=row["id"])
    return secret, _share_row(row)


def list_shares(app: App, actor: Actor) -> list[dict]:
    app.permissions.require(actor, "share.manage", Resource("share_link"))
    return [_share_row(r) for r in app.store.accounts.shares(app.permissions.fleets(actor, "share.manage"))]


def revoke_share(app: App, actor: Actor, share_id: int) -> dict:
    app.permissions.require(actor, "share.manage", Resource("share_link"))
    row = app.store.accounts.get_share(share_id)
    if not _sees(app, actor, "share.manage", row["fleet_id"]):
        raise NotFound(f"no share link {share_id}")
    row = app.store.accounts.revoke_share(share_id)
    record(app, actor, "share.revoke", fleet_id=row["fleet_id"], target=f"{row['kind']} {row['target_id']}")
    return _share_row(row)


def _share_row(row: dict) -> dict:
    expires = float(row.pop("expires_at_s"))
    return {**row, "expires_at": ms_to_iso(expires * 1000), "expired": expires <= time.time()}


# --- the audit log --------------------------------------------------------------------------


def audit_log(app: App, actor: Actor, limit: int = 200, offset: int = 0) -> list[dict]:
    """Newest first: the entries of the fleets the actor administers (all of them for the CLI)."""
    app.permissions.require(actor, "audit.read", Resource("audit_log"))
    return app.store.accounts.audit_entries(app.permissions.fleets(actor, "audit.read"), limit=limit, offset=offset)
