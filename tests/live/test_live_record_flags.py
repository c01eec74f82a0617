"""A live recording keeps its records' firmware flags, as a dump's segments do, so its trip is
detected from what the board flagged: a record whose period held a saturated sample is an
indicative shock in a live recording as in a dump (transport/indicative.py reads the flag).

Through the whole live path: a simulated board on a real pty, the real app on a real uvicorn
server, a real SQLite file."""

from __future__ import annotations

import numpy as np
import pytest
from live_testkit import BOARD_SERIAL, wait_until

from ingest.records import RecordFlag
from simulator.board import SimulatedBoard

KNOCK_EVERY = 97  # every 97th live record carries ACC_SATURATED, as the firmware flags a knock's record


class KnockedBoard(SimulatedBoard):
    """The bench board whose accelerometer railed once in every KNOCK_EVERY records' periods
    (the flag is what the firmware sets: a sample of the period sat at the part's range)."""

    def live_records(self, rate_hz, *, start_tick=0):
        for k, (rec, gps, nmea) in enumerate(super().live_records(rate_hz, start_tick=start_tick)):
            if k % KNOCK_EVERY == KNOCK_EVERY - 1:
                rec = rec.copy()
                rec["flags"] = int(rec["flags"]) | int(RecordFlag.ACC_SATURATED)
            yield rec, gps, nmea


@pytest.fixture(scope="module")
def simulated_board():
    """The knocked bench board in place of the kit's (tests/live/conftest.py puts it on a pty)."""
    return KnockedBoard("storage-box", seed=5, board_serial=BOARD_SERIAL, duration_scale=0.05)


def test_a_live_recording_stores_its_records_flags_and_its_trip_reads_them(client, board, server):
    r = client.post("/api/live/sessions", json={"port": board.port_path})
    assert r.status_code == 201, r.text
    session = r.json()
    client.post(f"/api/live/sessions/{session['id']}/stream", json={"rate_hz": 20}).raise_for_status()
    wait_until(lambda: len(board.log) >= 3 * KNOCK_EVERY + 20, "three flagged records streamed")
    r = client.delete(f"/api/live/sessions/{session['id']}/stream")
    rec_id = r.json()["recording_id"]
    rec = wait_until(
        lambda: (lambda x: x if x["status"] == "ready" else None)(client.get(f"/api/recordings/{rec_id}").json()),
        "the live recording to be closed",
    )

    series = server.application.store.recordings.read_series(rec_id, ["record_flags"])
    ticks = rec["start_tick"] + np.rint(series["t_s"] * rec["rate_hz"]).astype(np.int64)
    produced = {int(x["tick"]): int(x["flags"]) for x in board.log}
    stored = series["record_flags"]
    assert np.isfinite(stored).all(), "every stored live record has its flags"
    assert [int(f) for f in stored] == [produced[int(t)] for t in ticks], "the flags the board sent, record by record"
    knocked = ticks[(stored.astype(int) & int(RecordFlag.ACC_SATURATED)) != 0]
    assert knocked.size >= 2

    # the recording's trip (detected when it closed) has the shocks the flags say, indicative
    events = wait_until(
        lambda: (lambda e: e if e.status_code == 200 else None)(client.get(f"/api/recordings/{rec_id}/events")),
        "the live recording's events",
    ).json()
    shocks = [e for e in events if e["kind"] == "shock"]
    assert shocks, f"no shock from the saturated records; events: {events}"
    assert all(e["quality"] == "indicative" and e["saturated"] for e in shocks)
    # each at a flagged record (the middle of its period on the trip clock: t_s of the series)
    t_knock = (knocked - rec["start_tick"]) / rec["rate_hz"]
    for e in shocks:
        assert np.min(np.abs(t_knock - e["t_recording_s"])) <= 1.0 / rec["rate_hz"], (e["t_recording_s"], t_knock)
