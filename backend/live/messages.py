"""What the live path sends, as Pydantic models: the status of a live session and every
message of the WebSocket /api/live/ws (docs/live.md). The session builds these and the hub
serialises them once for every browser; /openapi.json lists them under components.schemas
(backend/api/schemas.py), so a client can be checked against them.

A message is serialised without the optional fields nobody set (`fix`, `gap_before`,
`rx_ms` of a row, `replay` of a samples message), as the page has always received them;
null stands for an unknown value (NaN).
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

import pydantic_core
from pydantic import BaseModel, ConfigDict, Field


class Message(BaseModel):
    """A model sent as JSON text: fields set by the sender, plus its `type`. A field that is
    not in the model is an error when the message is built, not a surprise in the browser."""

    model_config = ConfigDict(extra="forbid")
    _has_type: ClassVar[bool] = False  # decided once per class, not per message (a row is one too)

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        cls._has_type = "type" in cls.model_fields

    def model_post_init(self, __context) -> None:
        if self._has_type:
            self.model_fields_set.add("type")

    def to_json(self) -> str:
        return self.model_dump_json(exclude_unset=True)


class BoardIdentity(Message):
    serial: int | None = None
    model: str | None = None
    firmware: str | None = Field(None, description="major.minor")
    protocol_version: int | None = None
    format_version: int | None = None
    page_size: int | None = None
    page_count: int | None = None


class LinkStats(Message):
    bytes_rx: int | None = None
    frames_rx: int | None = None
    crc_errors: int | None = None
    resyncs: int | None = None
    bytes_discarded: int | None = None
    nmea_sentences: int | None = None
    nmea_rejected: int | None = None
    records_rx: int | None = None
    records_duplicate: int | None = None
    records_missing: int | None = None
    disconnects: int | None = None
    reconnects: int | None = None


class GpsStatus(Message):
    fix: int
    fix_name: str
    sats: int


class FlashStatus(Message):
    state: Literal["running", "done", "failed"]
    pages_done: int
    pages_total: int
    retries: int
    reconnects: int
    elapsed_s: float
    eta_s: float | None
    dump_id: int | None
    job_id: int | None
    duplicate: bool
    sha256: str | None
    error: str | None


class ViewerLink(Message):
    token: str
    client_path: str
    ws_path: str


class LiveStatus(Message):
    """GET /api/live/sessions/{id}, and the `session` of a status message."""

    id: str
    fleet_id: int | None = Field(
        description="the fleet it belongs to (its board's, else its opener's): the caller's role there decides"
    )
    port: str
    state: Literal["connecting", "connected", "unplugged", "closed"]
    board: BoardIdentity
    streaming: bool
    rate_hz: float | None
    measured_rate_hz: float | None
    records: int
    duplicates: int
    gaps: int
    missing_records: int
    crc_errors: int
    link: LinkStats
    gps: GpsStatus | None
    recording_id: int | None
    flash: FlashStatus | None
    viewer: ViewerLink | None
    error: str | None
    calibrating: bool = Field(
        False,
        description="a calibration wizard owns the stream: Start, Stop and Download flash are refused "
        "(409 wizard_running) until it is cancelled or has all its parts",
    )


class LiveRow(Message):
    """One fused record as the browsers get it (the store keeps every fused column)."""

    tick: int
    t_s: float | None
    utc_ms: float | None
    roll_deg: float | None
    pitch_deg: float | None
    heading_deg: float | None
    alt_m: float | None
    airspeed_mps: float | None
    speed_mps: float | None
    course_deg: float | None
    lat_deg: float | None
    lon_deg: float | None
    east_m: float | None
    north_m: float | None
    up_m: float | None
    gps_valid: float | None
    fix: bool | None = Field(None, description="present (true) on rows carrying a GPS fix")
    gap_before: bool | None = Field(None, description="present (true) on the first row after a gap")
    rx_ms: float | None = Field(None, description="wall-clock ms when the frame left the port")


class SessionsMessage(Message):
    """First message on a socket: the sessions watched."""

    type: Literal["sessions"] = "sessions"
    sessions: list[LiveStatus]


class StatusMessage(Message):
    """On every change of a session, and once a second while it streams."""

    type: Literal["status"] = "status"
    session: LiveStatus


class SamplesMessage(Message):
    """Fused rows, normally one per message; all that waited when the session fell behind;
    after the snapshot, a streaming session's last minute with `replay` true."""

    type: Literal["samples"] = "samples"
    session: str
    rows: list[LiveRow]
    replay: bool | None = Field(None, description="present (true) on the rows replayed to a socket that joins")


class SamplesBatch:
    """A samples message of the live worker: SamplesMessage's schema, its rows the wire dicts
    `backend.live.stream` makes from a batch's fused columns (WIRE_FIELDS and `tick`, NaN already
    null, `fix` / `gap_before` / `rx_ms` present only where they apply). It is serialised by one
    call of pydantic-core's serialiser for the batch (the one the models use, without a LiveRow
    model per row: building those was 37 % of the worker's time at 8 boards, and stdlib json's
    float formatting costs twice the models', docs/benchmarks/live.md). The bytes decode to what
    SamplesMessage(...).to_json() gives for the same rows (tests/live/test_live_messages.py)."""

    __slots__ = ("session", "rows", "replay")

    def __init__(self, session: str, rows: list[dict], replay: bool = False):
        self.session, self.rows, self.replay = session, rows, replay

    def to_json(self) -> str:
        message: dict = {"type": "samples", "session": self.session, "rows": self.rows}
        if self.replay:
            message["replay"] = True
        # a NaN or infinity is null, as the models write it (ser_json_inf_nan="null"), never invalid JSON
        return pydantic_core.to_json(message, inf_nan_mode="null").decode()


class FlashMessage(Message):
    type: Literal["flash"] = "flash"
    session: str
    flash: FlashStatus


class ClosedMessage(Message):
    type: Literal["closed"] = "closed"
    session: str


LiveMessage = Annotated[
    SessionsMessage | StatusMessage | SamplesMessage | FlashMessage | ClosedMessage, Field(discriminator="type")
]
