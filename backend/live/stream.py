"""One streaming run of a live session: from start_stream to stop_stream (or disconnect).

Each run is one recording. Records pass the tick ledger (exactly once, gaps marked),
then the streaming filter, then go to the browsers (first, for latency), the 3D view and
the recorder. A GPS fix is attached to the first sensor record at or after its tick, as
`fusion.conversion` does for a dump, so the stored series is what the batch filter gives.
"""

from __future__ import annotations

import collections
import logging
import time
from typing import TYPE_CHECKING

import numpy as np

from ingest import record_counter
from ingest.record_counter import CounterGap, TickLedger

if TYPE_CHECKING:
    from backend.live.session import LiveSession

log = logging.getLogger(__name__)

# Fields sent to browsers per record (the full FUSED_COLUMNS row goes to the store).
WIRE_FIELDS = (
    "t_s",
    "utc_ms",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "alt_m",
    "airspeed_mps",
    "speed_mps",
    "course_deg",
    "lat_deg",
    "lon_deg",
    "east_m",
    "north_m",
    "up_m",
    "gps_valid",
)
_WIRE_KEYS = ("tick", *WIRE_FIELDS)  # a wire row's keys in LiveRow's order


class LiveStream:
    def __init__(self, session: LiveSession, rate_hz: float):
        self.session = session
        self.rate_hz = float(rate_hz)
        self.ledger = TickLedger()  # restarts of the board's counter end the run upstream (the session)
        self.gaps: list[dict] = []  # the recording's gaps, in the words of its damage report
        self.fuser = session.services.make_fuser(session, self.rate_hz)
        self.recorder = None
        self.recording_id: int | None = None
        self._gps: collections.deque = collections.deque()
        self._held: list[dict] = []  # batches (columns) made before the run's clock was decided, not stored yet
        self._pending: list[tuple] = []  # records past the ledger, waiting to be fused as one batch
        self.started_wall_ms = time.time() * 1000.0
        self.crc_errors_at_start = int(session.link_stats().get("crc_errors", 0) or 0)
        self.viewer = session.services.live_scene(session)

    def on_gps(self, rec: np.void) -> None:
        self._gps.append(rec)

    def _gps_for(self, tick: int) -> np.void | None:
        """The newest fix whose tick is at or before this record (older ones superseded).

        A fix that arrives after its own sensor record goes with the next record: one
        sample later than a dump would place it, never held back at the cost of latency."""
        found = None
        while self._gps and not record_counter.is_newer(int(self._gps[0]["tick"]), tick):
            found = self._gps.popleft()
        return found

    def _open_recording(self, first_tick: int) -> None:
        self.recorder = self.session.services.recorder(
            self.session,
            board_serial=int(self.session.board["serial"]),
            rate_hz=self.rate_hz,
            start_tick=first_tick,
            start_utc_ms=None,  # from its first stored rows, on the clock the run decided (fuser.clock())
        )
        self.recording_id = self.recorder.recording_id
        self.session.push_status(force=True)

    def on_sensor(self, rec: np.void, rx_ms: float | None = None) -> None:
        """One live record; rx_ms: wall-clock time its frame was decoded from the port.

        The record passes the ledger now and waits, with the fix that goes with it, until
        `flush` fuses everything waiting as one batch (the session flushes after each pass
        over its queue, before any other kind of event)."""
        tick = int(rec["tick"])
        decision = self.ledger.accept(tick)
        if not decision.keep:
            return
        if self.recorder is None:
            self._open_recording(tick)
        gap_before = decision.gap is not None
        if gap_before:
            self.flush()  # the rows before the gap are stored before it is
            self.gaps.append(self._gap_dict(decision.gap))
            self.recorder.gap(self.gaps[-1], self.damage())
            self.fuser.note_gap()
        t_s = self.ledger.offset(tick) / self.rate_hz
        self._pending.append((tick, t_s, rec, self._gps_for(tick), rx_ms, gap_before))

    def flush(self) -> int:
        """Fuse the records waiting (numpy over the batch), then send, show and store their rows;
        the number of rows. The rows stay columns (numpy) up to the wire: one dict per row is
        made only for the browsers' message, none for the store."""
        if not self._pending:
            return 0
        pending, self._pending = self._pending, []
        records = np.array([p[2] for p in pending], dtype=pending[0][2].dtype)
        decided = self.fuser.clock_decided
        cols = self.fuser.push_columns([p[1] for p in pending], records, [p[3] for p in pending])
        cols["record_flags"] = records["flags"].astype(np.float64)  # stored as a dump's records' are
        wires = self._wire_rows(cols, pending)
        self.session.publish_rows(wires)
        recent = self.session.recent
        recent.extend(wires)
        while recent and wires[-1]["t_s"] - recent[0]["t_s"] > 60.0:
            recent.popleft()
        if self.viewer is not None:
            self.viewer.push_rows(wires)
        self._store(cols, restamp=not decided)
        return len(pending)

    @staticmethod
    def _wire_rows(cols: dict[str, np.ndarray], pending: list[tuple]) -> list[dict]:
        """The browsers' rows of a batch: the tick and WIRE_FIELDS (NaN and infinities as None), and
        fix / rx_ms / gap_before where they apply (absent otherwise, as the page expects). The
        columns are stacked into one block so the finite test and the conversion to Python floats
        are one numpy call each for the batch, not one per field (at the worker's batch of two
        records, numpy's per-call cost was most of this function's)."""
        block = np.stack([cols[k] for k in WIRE_FIELDS])  # (fields, rows)
        finite = np.isfinite(block)
        values = block.tolist() if finite.all() else np.where(finite, block, None).tolist()
        ticks = [p[0] for p in pending]
        wires = [dict(zip(_WIRE_KEYS, row)) for row in zip(ticks, *values)]
        for wire, (_tick, _t, _rec, _gps, rx_ms, gap_before), fix in zip(wires, pending, cols["at_fix"].tolist()):
            if fix:
                wire["fix"] = True
            if rx_ms is not None:
                wire["rx_ms"] = round(rx_ms, 1)
            if gap_before:
                wire["gap_before"] = True
        return wires

    def _store(self, cols: dict[str, np.ndarray], restamp: bool) -> None:
        """To the recorder, once the run's clock is decided: rows made before are re-stamped on
        it, so the stored utc_ms is one clock that never runs backwards. restamp: the clock was
        undecided when this batch began (its rows before the deciding fix are on the host's)."""
        if not self.fuser.clock_decided:
            self._held.append(cols)
            return
        if restamp:
            for held in [*self._held, cols]:
                held["utc_ms"] = self.fuser.restamp(held["t_s"])
                self.recorder.add_columns(held)
            self._held = []
            return
        self.recorder.add_columns(cols)

    def _gap_dict(self, gap: CounterGap) -> dict:
        """A gap as the damage report stores it; at_t_s: session time of the first record after it."""
        return {
            "after_tick": gap.after_tick,
            "missing_records": gap.missing_records,
            "reason": gap.reason,
            "at_t_s": self.ledger.offset(gap.next_tick) / self.rate_hz,
        }

    def finish(self) -> None:
        self.flush()
        if self.fuser.altitude_reference and self.fuser.altitude_reference.startswith("GPS"):
            self.session.altitude_ref_pa = self.fuser.p_ref_pa
        if self.recorder is None:
            return
        for held in self._held:  # a run shorter than the wait for a fix: the host's clock it had
            self.recorder.add_columns(held)
        self._held = []
        self.recorder.finish(self.damage())

    def damage(self) -> dict:
        """The live recording's damage report, in the words of a dump's (ingest.records.DamageReport)."""
        link = self.session.link_stats()
        return {
            "source": "live",
            "port": self.session.port,
            "records_salvaged": self.ledger.kept,
            "records_dropped": self.ledger.missing,
            "duplicates_dropped": self.ledger.duplicates,
            "gaps": list(self.gaps),
            "first_tick": self.ledger.first_tick,
            "last_tick": self.ledger.last_tick,
            "crc_errors": int(link.get("crc_errors", 0) or 0) - self.crc_errors_at_start,
            "rate_hz": self.rate_hz,
            "clock": self.fuser.clock(),
            "altitude_reference": self.fuser.altitude_reference or "none (no fix and no pressure reference yet)",
        }
