"""Sign-in and sign-out, fleets and their members, API tokens, share links, the audit log.

The session is a random secret in an HttpOnly, SameSite=Lax cookie (Secure over HTTPS, or
always with the `secure_cookies` setting); the database keeps its SHA-256 only.
"""

from __future__ import annotations

from typing import Annotated, Literal

from annotated_types import Interval
from fastapi import APIRouter, Query, Request, Response
from fastapi.responses import RedirectResponse
from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from backend.api.common import (
    ERRORS,
    SESSION_COOKIE,
    SHARE_COOKIE,
    App,
    Caller,
    ErrorResponse,
    OneLine,
    SqlInt,
    SqlOffset,
)
from backend.errors import NotFound
from backend.usecases import accounts

router = APIRouter(tags=["accounts"], responses={**ERRORS, 409: ERRORS[404], 429: {"model": ErrorResponse}})

Role = Literal["viewer", "operator", "admin"]
# An id in a JSON body: exact in a double (2**53), so a client's JSON parser cannot round it
# past the bound; no fleet, recording or dump id comes near it.
BodyId = Annotated[int, Interval(ge=0, le=1 << 53)]
Password = Annotated[str, StringConstraints(min_length=1, max_length=1024)]
Secret = Annotated[str, StringConstraints(min_length=16, max_length=200, pattern=r"^[A-Za-z0-9_-]+$")]


class SignIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: OneLine
    password: Password


class FleetRole(BaseModel):
    id: int
    name: str
    role: Role
    actions: list[str] = Field(
        description="what the role allows in this fleet (backend/permissions.py ROLE_ACTIONS): the pages show "
        "the controls of a board, dump, recording, trip or live session by its `fleet_id` and these"
    )


class SharedThing(BaseModel):
    kind: Literal["recording", "dump"]
    id: int


class Me(BaseModel):
    kind: Literal["anonymous", "user", "token", "share", "cli", "system", "worker"] = Field(
        description="anonymous: not signed in; user: signed in; token: an API token; share: a share link's reader"
    )
    name: str
    fleets: list[FleetRole] = Field(description="the fleets one is a member of, with one's role in each")
    shared: list[SharedThing] = Field(description="what a share link reads (empty for everyone else)")


def _cookie_secure(request: Request, app) -> bool:
    return request.url.scheme == "https" or app.settings.secure_cookies


def _set_cookie(response: Response, request: Request, app, name: str, value: str, max_age_s: float) -> None:
    response.set_cookie(
        name,
        value,
        max_age=int(max_age_s),
        httponly=True,
        samesite="lax",
        secure=_cookie_secure(request, app),
        path="/",
    )


def _client(request: Request) -> str:
    return request.client.host if request.client else "unknown"


@router.get("/api/session", response_model=Me)
def who_am_i(app: App, actor: Caller) -> Me:
    """Who this request is from (anonymous when not signed in): the dashboard's shell shows it."""
    return Me(**accounts.whoami(app, actor))


@router.post("/api/session", response_model=Me)
def sign_in(body: SignIn, request: Request, response: Response, app: App, actor: Caller) -> Me:
    """Sign in: sets the session cookie. Wrong name or password: 401; too many failures for the
    account or from this address: 429 with `retry_after_s`."""
    secret, user = accounts.sign_in(app, actor, body.name, body.password, client=_client(request))
    _set_cookie(response, request, app, SESSION_COOKIE, secret, app.settings.session_days * 86_400)
    return Me(**accounts.whoami(app, accounts.actor_of_user(app, user)))


@router.delete("/api/session", status_code=204)
def sign_out(request: Request, app: App, actor: Caller) -> Response:
    """Sign out: the session ends in the database and its cookie is cleared (a share link's too)."""
    secret = request.cookies.get(SESSION_COOKIE)
    if secret:
        accounts.sign_out(app, actor, secret)
    response = Response(status_code=204)
    for name in (SESSION_COOKIE, SHARE_COOKIE):
        response.delete_cookie(name, path="/", httponly=True, samesite="lax", secure=_cookie_secure(request, app))
    return response


@router.get(
    "/api/session/link/{secret}",
    status_code=303,
    response_class=RedirectResponse,
    responses={303: {"description": "signed in: to the dashboard"}},
)
def sign_in_by_link(secret: Secret, request: Request, app: App, actor: Caller) -> RedirectResponse:
    """A one-time sign-in link (`mrec demo`, `mrec users link NAME`): signs in and goes to the
    dashboard; a second use is 401."""
    session, _ = accounts.redeem_sign_in_link(app, actor, secret)
    response = RedirectResponse("/", status_code=303)
    _set_cookie(response, request, app, SESSION_COOKIE, session, app.settings.session_days * 86_400)
    return response


# --- fleets and members ---------------------------------------------------------------------


class Fleet(BaseModel):
    id: int
    name: str
    created_at: str
    n_boards: int
    n_members: int
    role: Role | None = Field(description="the caller's role in it")
    calibration_interval_days: float = Field(
        description="its boards' calibrations are due this long after they were installed (its own, else the service's)"
    )
    calibration_interval_set: bool = Field(description="false: the service's calibration_interval_days")


class FleetPatch(BaseModel):
    """Only the fields given change."""

    model_config = ConfigDict(extra="forbid")

    calibration_interval_days: float | None = Field(
        ge=1,
        le=3650,
        description="days from a board's calibration to its next (1 to 3650); null: back to the service's default",
    )


class Member(BaseModel):
    user_id: int
    name: str
    role: Role


class MemberPut(BaseModel):
    model_config = ConfigDict(extra="forbid")

    role: Role


@router.get("/api/fleets", response_model=list[Fleet])
def list_fleets(app: App, actor: Caller) -> list[Fleet]:
    return [Fleet(**f) for f in accounts.list_fleets(app, actor)]


@router.patch("/api/fleets/{fleet_id}", response_model=Fleet)
def patch_fleet(fleet_id: SqlInt, body: FleetPatch, app: App, actor: Caller) -> Fleet:
    """Set the fleet's calibration interval (its admins); the fleet after it."""
    return Fleet(**accounts.set_fleet_calibration_interval(app, actor, fleet_id, body.calibration_interval_days))


@router.get("/api/fleets/{fleet_id}/members", response_model=list[Member])
def list_members(fleet_id: SqlInt, app: App, actor: Caller) -> list[Member]:
    """The fleet's members and their roles (its admins)."""
    return [Member(**m) for m in accounts.list_members(app, actor, fleet_id)]


@router.put("/api/fleets/{fleet_id}/members/{name}", response_model=list[Member])
def set_member(fleet_id: SqlInt, name: OneLine, body: MemberPut, app: App, actor: Caller) -> list[Member]:
    """Give a user (by name) a role in the fleet; the fleet's members after it."""
    return [Member(**m) for m in accounts.set_member(app, actor, fleet_id, name, body.role)]


@router.delete("/api/fleets/{fleet_id}/members/{name}", response_model=list[Member])
def remove_member(fleet_id: SqlInt, name: OneLine, app: App, actor: Caller) -> list[Member]:
    """Take a user out of the fleet (a fleet keeps one admin: 409)."""
    return [Member(**m) for m in accounts.set_member(app, actor, fleet_id, name, None)]


# --- API tokens ---------------------------------------------------------------------------


class TokenIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    fleet_id: BodyId
    name: OneLine = Field(description="what it is for, e.g. the ingest station's name")
    role: Role


class Token(BaseModel):
    id: int
    name: str
    fleet_id: int
    fleet: str
    role: Role
    created_by: str
    created_at: str
    last_used_at: str | None
    revoked_at: str | None


class NewToken(Token):
    token: str = Field(description="the secret, shown this once: send it as `Authorization: Bearer TOKEN`")


@router.get("/api/tokens", response_model=list[Token])
def list_tokens(app: App, actor: Caller) -> list[Token]:
    """The API tokens of the fleets the caller administers (never their secrets)."""
    return [Token(**t) for t in accounts.list_tokens(app, actor)]


@router.post("/api/tokens", response_model=NewToken, status_code=201)
def create_token(body: TokenIn, app: App, actor: Caller) -> NewToken:
    token, row = accounts.create_token(app, actor, body.fleet_id, body.name, body.role)
    return NewToken(**row, token=token)


@router.delete("/api/tokens/{token_id}", response_model=Token)
def revoke_token(token_id: SqlInt, app: App, actor: Caller) -> Token:
    """Revoke a token: its next request is 401. Revoking twice keeps the first time."""
    return Token(**accounts.revoke_token(app, actor, token_id))


# --- share links ----------------------------------------------------------------------------


class ShareIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["recording", "dump"]
    target_id: BodyId
    expires_in_s: Annotated[float, Interval(ge=60, le=accounts.SHARE_MAX_S)] = Field(
        default=7 * 86_400.0, description="how long the link works (a minute to a year; a week by default)"
    )


class Share(BaseModel):
    id: int
    kind: Literal["recording", "dump"]
    target_id: int
    fleet_id: int
    created_by: str
    created_at: str
    expires_at: str
    expired: bool
    revoked_at: str | None


class NewShare(Share):
    url: str = Field(description="the link, shown this once: it opens the recording read-only, without an account")


@router.get("/api/shares", response_model=list[Share])
def list_shares(app: App, actor: Caller) -> list[Share]:
    return [Share(**s) for s in accounts.list_shares(app, actor)]


@router.post("/api/shares", response_model=NewShare, status_code=201)
def create_share(body: ShareIn, request: Request, app: App, actor: Caller) -> NewShare:
    secret, row = accounts.create_share(app, actor, body.kind, body.target_id, body.expires_in_s)
    return NewShare(**row, url=str(request.base_url).rstrip("/") + f"/share/{secret}")


@router.delete("/api/shares/{share_id}", response_model=Share)
def revoke_share(share_id: SqlInt, app: App, actor: Caller) -> Share:
    return Share(**accounts.revoke_share(app, actor, share_id))


@router.get(
    "/share/{secret}",
    status_code=303,
    response_class=RedirectResponse,
    responses={303: {"description": "to the shared recording, read-only"}},
)
def open_share(secret: Secret, request: Request, app: App) -> RedirectResponse:
    """Open a share link: a read-only cookie for what it shares, then its recording's page (a
    dump: its first recording). An expired or revoked link is 404."""
    actor = accounts.actor_of_share(app, secret)
    if actor is None:
        raise NotFound("this share link has expired or was revoked", code="share_expired")
    recordings = sorted(i for k, i in actor.shared if k == "recording")
    response = RedirectResponse(f"/#/recordings/{recordings[0]}" if recordings else "/", status_code=303)
    _set_cookie(response, request, app, SHARE_COOKIE, secret, accounts.SHARE_MAX_S)
    return response


# --- the audit log --------------------------------------------------------------------------


class AuditEntry(BaseModel):
    id: int
    at: str
    actor: str
    action: str
    fleet_id: int | None
    target: str
    detail: dict


@router.get("/api/audit", response_model=list[AuditEntry])
def audit_log(
    app: App,
    actor: Caller,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[SqlOffset, Query()] = 0,
) -> list[AuditEntry]:
    """Who uploaded, installed a calibration, changed a member, deleted what, created or revoked
    a token or link: newest first, for the fleets the caller administers."""
    return [AuditEntry(**e) for e in accounts.audit_log(app, actor, limit=limit, offset=offset)]
