"""Live monitoring through the web service: a simulated board on a real pty, the real app
on a real uvicorn server, a real WebSocket client, a real SQLite file."""

from __future__ import annotations

import hashlib
import math
import re

import numpy as np
from live_testkit import BOARD_SERIAL, wait_until


def _connect(client, board) -> dict:
    r = client.post("/api/live/sessions", json={"port": board.port_path})
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["state"] == "connected" and s["board"]["serial"] == BOARD_SERIAL
    return s


def _stored_ticks(client, recording: dict) -> np.ndarray:
    """The board ticks of a stored live recording: start tick + t_s * rate (t_s is tick-based)."""
    series = client.get(f"/api/recordings/{recording['id']}/series", params={"fields": "roll_deg"}).json()
    t = np.asarray(series["t_s"], dtype=float)
    return recording["start_tick"] + np.rint(t * recording["rate_hz"]).astype(np.int64)


def _finished_recording(client, recording_id: int) -> dict:
    return wait_until(
        lambda: (lambda r: r if r["status"] == "ready" else None)(client.get(f"/api/recordings/{recording_id}").json()),
        "the live recording to be closed",
    )


def test_ports_list_the_configured_board(client, board):
    ports = client.get("/api/live/ports").json()
    assert board.port_path in [p["port"] for p in ports]


def test_stream_reaches_websocket_with_fused_values_and_is_stored(client, board, ws):
    s = _connect(client, board)
    r = client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 50})
    assert r.status_code == 200, r.text
    rows = ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 100 and ws.rows(s["id"]), "100 fused rows")
    assert all(math.isfinite(r["roll_deg"]) and math.isfinite(r["pitch_deg"]) for r in rows[10:100])
    ticks = [r["tick"] for r in rows]
    assert ticks == sorted(set(ticks)), "each record once, in order"
    status = ws.wait_for(
        lambda m: (ws.last_status(s["id"]) or {}).get("records", 0) >= 100 and ws.last_status(s["id"]),
        "a status with the record count",
    )
    assert status["streaming"] and status["rate_hz"] == 50 and status["board"]["serial"] == BOARD_SERIAL

    r = client.delete(f"/api/live/sessions/{s['id']}/stream")
    assert r.status_code == 200 and not r.json()["streaming"]
    rec = _finished_recording(client, r.json()["recording_id"])
    assert rec["source"] == "live" and rec["board_serial"] == BOARD_SERIAL
    received = {r["tick"] for r in ws.rows(s["id"])}
    stored = _stored_ticks(client, rec)
    assert len(stored) == rec["n_samples"] == len(received)
    assert set(stored.tolist()) == received
    assert rec["damage"]["gaps"] == [] and rec["damage"]["records_dropped"] == 0


def test_rate_out_of_range_is_refused(client, board):
    s = _connect(client, board)
    for bad in (1, 4.9, 101, 1000):
        r = client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": bad})
        assert r.status_code == 422, (bad, r.text)
        assert "error" in r.json()
    assert client.get(f"/api/live/sessions/{s['id']}").json()["streaming"] is False


def test_a_port_neither_listed_nor_configured_is_not_allowed(client, tmp_path, board):
    """Issue 10.2: only the ports the system lists or the administrator configured are opened;
    a missing path, an existing file, a tty not configured and every pyserial URL get the same
    answer, which says nothing about the server's file system."""
    existing = tmp_path / "exists.txt"
    existing.write_text("x")
    asked = [
        str(tmp_path / "no-such-tty"),
        str(existing),
        "/dev/null",
        "socket://127.0.0.1:8204",
        "rfc2217://127.0.0.1:8204",
        "loop://",
        "spy://" + board.port_path,
        "hwgrep://.*",
        board.port_path + "/../ttyMREC0",
    ]
    answers = set()
    for port in asked:
        r = client.post("/api/live/sessions", json={"port": port})
        assert r.status_code == 403, (port, r.text)
        error = r.json()["error"]
        assert error["code"] == "port_not_allowed" and error["message"].startswith("not an allowed port"), error
        answers.add(r.text)
    assert len(answers) == 1, "every refused port gets the same words"
    assert client.get("/api/live/sessions").json() == []


def test_a_configured_url_is_allowed(tmp_path):
    """A pyserial URL the administrator configured is opened (here loop://, which answers
    nothing: a clear 502 about the board, not a refusal)."""
    import httpx
    from server_testkit import ServerThread

    from backend.settings import load_settings

    with ServerThread(load_settings(tmp_path / "data", serial_ports=("loop://",))) as srv:
        r = httpx.post(srv.url + "/api/live/sessions", json={"port": "loop://"}, timeout=120)
    assert r.status_code != 403, r.text
    assert r.json()["error"]["code"] != "port_not_allowed"


def test_unplug_and_replug_mid_stream_recovers_and_marks_the_gap(client, board, ws):
    s = _connect(client, board)
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 50}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 50, "rows before the unplug")
    board.unplug()
    ws.wait_for(lambda m: (ws.last_status(s["id"]) or {}).get("state") == "unplugged", "the unplugged status")
    produced_before = board.stats.records_produced
    wait_until(lambda: board.stats.records_produced >= produced_before + 25, "the board to record while unplugged")
    n_before = len(ws.rows(s["id"]))
    board.replug()
    ws.wait_for(lambda m: (ws.last_status(s["id"]) or {}).get("state") == "connected", "the session to reconnect")
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= n_before + 50, "rows after the replug")
    open_id = client.get(f"/api/live/sessions/{s['id']}").json()["recording_id"]
    growing = wait_until(
        lambda: (lambda r: r if r["damage"].get("gaps") else None)(client.get(f"/api/recordings/{open_id}").json()),
        "the gap stored while the recording is open",
    )
    assert growing["status"] == "recording", "a crash from here on still leaves the gap in the database"
    assert (
        growing["damage"]["gaps"][0]["reason"] == "unplugged" and growing["damage"]["gaps"][0]["missing_records"] >= 25
    )
    r = client.delete(f"/api/live/sessions/{s['id']}/stream")
    rec = _finished_recording(client, r.json()["recording_id"])
    assert rec["id"] == open_id

    rows = ws.rows(s["id"])
    received = [r["tick"] for r in rows]
    assert received == sorted(set(received))
    stored = _stored_ticks(client, rec)
    assert stored.tolist() == received, "every record received is stored exactly once"
    gaps = rec["damage"]["gaps"]
    assert len(gaps) >= 1 and gaps[0]["reason"] == "unplugged" and gaps[0]["missing_records"] >= 25
    assert rec["damage"]["records_dropped"] == sum(g["missing_records"] for g in gaps)
    assert any(r.get("gap_before") for r in rows), "the browser is told where the gap is"
    jump = np.diff(stored)
    assert int((jump - 1).sum()) == rec["damage"]["records_dropped"]
    logged = {int(r["tick"]) for r in board.log}
    assert set(received) <= logged, "nothing stored that the board did not produce"


def test_garbage_mid_stream_loses_nothing(client, board, ws):
    s = _connect(client, board)
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 100}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 50, "rows before the garbage")
    rng = np.random.default_rng(7)
    for _ in range(5):
        board.inject_garbage(rng.integers(0, 256, 300, dtype=np.uint8).tobytes())
        board.inject_garbage(b"\xa5\x5a\x90\x00\x28\x00" + bytes(20))  # a false sync with a plausible header
        board.inject_garbage(b"$GPGGA,garbage*00\r\n")
    n = len(ws.rows(s["id"]))
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= n + 100, "rows after the garbage")
    r = client.delete(f"/api/live/sessions/{s['id']}/stream")
    rec = _finished_recording(client, r.json()["recording_id"])
    stored = _stored_ticks(client, rec)
    assert np.all(np.diff(stored) == 1), "no record lost or repeated"
    assert rec["damage"]["gaps"] == []
    status = client.get(f"/api/live/sessions/{s['id']}").json()
    assert status["link"]["bytes_discarded"] >= 1500


def test_live_recording_is_queryable_like_any_other(client, board, ws):
    s = _connect(client, board)
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 20}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 40, "40 rows")
    r = client.delete(f"/api/live/sessions/{s['id']}/stream")
    rec_id = r.json()["recording_id"]
    _finished_recording(client, rec_id)
    listed = client.get("/api/recordings", params={"board": BOARD_SERIAL}).json()
    items = listed if isinstance(listed, list) else listed.get("items", listed.get("recordings", []))
    assert rec_id in [x["id"] for x in items]
    series = client.get(f"/api/recordings/{rec_id}/series", params={"fields": "roll_deg,pitch_deg,heading_deg"})
    assert series.status_code == 200, series.text
    csv = client.get(f"/api/recordings/{rec_id}/export.csv")
    assert csv.status_code == 200 and csv.text.count("\n") >= 40


def test_download_flash_matches_the_board_and_dedups_with_an_upload(client, board, ws):
    s = _connect(client, board)
    r = client.post(f"/api/live/sessions/{s['id']}/flash")
    assert r.status_code == 202, r.text
    done = ws.wait_for(
        lambda m: next((x["flash"] for x in m if x.get("type") == "flash" and x["flash"]["state"] != "running"), None),
        "the download to end",
        timeout=120,
    )
    assert done["state"] == "done", done
    progress = [x["flash"] for x in ws.messages if x.get("type") == "flash" and x["flash"]["state"] == "running"]
    assert progress and progress[-1]["pages_total"] == board.identity.page_count
    assert [p["pages_done"] for p in progress] == sorted(p["pages_done"] for p in progress)
    image = board.flash_image()
    assert done["sha256"] == hashlib.sha256(image).hexdigest()
    dump = client.get(f"/api/dumps/{done['dump_id']}").json()
    assert dump["sha256"] == done["sha256"] and dump["source"] == "serial"
    assert re.fullmatch(rf"board-{BOARD_SERIAL}-flash-\d{{8}}T\d{{6}}Z\.bin", dump["filename"]), (
        "named as `mrec ingest --serial` names it (backend/usecases/flash.py)"
    )
    jobs = client.get(f"/api/dumps/{done['dump_id']}/jobs").json()
    assert done["job_id"] in [j["id"] for j in jobs], "queued for fusion like an upload"
    up = client.post("/api/dumps", files={"file": ("same.bin", image, "application/octet-stream")})
    assert up.status_code == 200, up.text  # the same bytes again: the existing dump, not a new row
    body = up.json()
    assert (body.get("dump") or body)["id"] == done["dump_id"]


def test_the_3d_model_follows_the_live_attitude(client, board, ws, server):
    s = _connect(client, board)
    assert s["viewer"]["ws_path"].startswith("/viewer/ws/")
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 50}).raise_for_status()
    ws.wait_for(lambda m: sum(1 for r in ws.rows(s["id"]) if r.get("fix")) >= 3, "three GPS fixes")
    view = server.hub.get(s["viewer"]["token"])
    scene = view.scene
    assert scene.n_poses == 0, "no pose is sent while nobody looks at the 3D view"
    import viser
    import websockets.sync.client

    # a viser client through the same-origin relay, as the page's iframe connects
    viewer_ws = websockets.sync.client.connect(
        server.ws_url + s["viewer"]["ws_path"],
        subprotocols=[f"viser-v{viser.__version__}"],
        max_size=None,
        additional_headers=server.ws_headers,
    )
    try:
        wait_until(lambda: scene.n_poses >= 10, "poses sent to the 3D view")
        from scipy.spatial.transform import Rotation

        from backend.viewer import body_to_enu

        handle = view.server.scene.get_handle_by_name(scene.VEHICLE)

        def posed_by_a_recent_row() -> bool:
            w, x, y, z = handle.wxyz
            shown = Rotation.from_quat([x, y, z, w])
            recent = ws.rows(s["id"])[-50:]  # poses go out at most 20 times a second: one of the last rows
            return (
                min(
                    np.degrees(
                        (
                            shown.inv() * body_to_enu([r["roll_deg"]], [r["pitch_deg"]], [r["heading_deg"]])[0]
                        ).magnitude()
                    )
                    for r in recent
                )
                < 0.01
            )

        wait_until(posed_by_a_recent_row, "the model posed by a recent fused attitude")
    finally:
        viewer_ws.close()
    wait_until(lambda: len(scene._pieces) >= 1, "a piece of track in the 3D view")
    client.delete(f"/api/live/sessions/{s['id']}/stream")


def test_connecting_twice_gives_the_same_session_and_disconnect_closes_the_recording(client, board, ws):
    s = _connect(client, board)
    again = client.post("/api/live/sessions", json={"port": board.port_path})
    assert again.status_code == 200 and again.json()["id"] == s["id"]
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 10}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 10, "10 rows")
    rec_id = client.get(f"/api/live/sessions/{s['id']}").json()["recording_id"]
    assert client.delete(f"/api/live/sessions/{s['id']}").status_code == 204
    assert client.get("/api/live/sessions").json() == []
    ws.wait_for(lambda m: any(x.get("type") == "closed" and x["session"] == s["id"] for x in m), "the closed message")
    rec = _finished_recording(client, rec_id)
    assert rec["n_samples"] == len({r["tick"] for r in ws.rows(s["id"])})
    assert client.get(f"/api/live/sessions/{s['id']}").status_code == 404


def test_download_interrupted_by_an_unplug_resumes_where_it_stopped(server, client, simulated_board, ws, tmp_path):
    from simulator.pty_board import PtyBoard

    # paced at 8 Mbaud: the whole chip takes about 5 s, so the unplug lands mid-download
    board = PtyBoard(simulated_board, link_path=tmp_path / "ttyPACED", baud=8_000_000, register=False).start()
    # configured, as `mrec serve --serial-port PORT` does: a live session opens only allowed ports
    server.application.settings = server.application.settings.with_serial_port(board.port_path)
    try:
        _download_unplug_replug(client, board, ws)
    finally:
        board.stop()


def _download_unplug_replug(client, board, ws):
    s = _connect(client, board)
    board.wait_image()
    client.post(f"/api/live/sessions/{s['id']}/flash").raise_for_status()
    ws.wait_for(
        lambda m: any(x.get("type") == "flash" and x["flash"]["pages_done"] >= 1000 for x in m), "a thousand pages"
    )
    board.unplug()
    ws.wait_for(lambda m: (ws.last_status(s["id"]) or {}).get("state") == "unplugged", "the unplugged status")
    at_unplug = max(x["flash"]["pages_done"] for x in ws.messages if x.get("type") == "flash")
    board.replug()
    done = ws.wait_for(
        lambda m: next((x["flash"] for x in m if x.get("type") == "flash" and x["flash"]["state"] != "running"), None),
        "the download to end",
        timeout=120,
    )
    assert done["state"] == "done", done
    assert done["reconnects"] >= 1 and at_unplug < done["pages_total"]
    assert done["sha256"] == hashlib.sha256(board.flash_image()).hexdigest()


def test_a_live_recording_left_open_by_a_crash_is_closed_when_the_board_streams_again(client, board, ws, settings):
    from backend.store import SqliteStore

    store = SqliteStore(settings)  # what a service that crashed had written
    try:
        orphan = store.recordings.create_live(BOARD_SERIAL, 50.0, start_tick=0)
        store.recordings.append_samples(orphan, {"t_s": np.arange(5) / 50.0, "roll_deg": np.zeros(5)})
        gap = {"after_tick": 4, "missing_records": 7, "reason": "unplugged", "at_t_s": 0.24}
        store.recordings.update_live_damage(orphan, {"source": "live", "gaps": [gap], "records_dropped": 7})
    finally:
        store.close()
    assert client.get(f"/api/recordings/{orphan}").json()["status"] == "recording"
    s = _connect(client, board)
    client.post(f"/api/live/sessions/{s['id']}/stream", json={"rate_hz": 20}).raise_for_status()
    ws.wait_for(lambda m: len(ws.rows(s["id"])) >= 5, "rows of the new session")
    rec = _finished_recording(client, orphan)
    assert rec["damage"]["interrupted"] is True and rec["n_samples"] == 5
    assert rec["damage"]["gaps"] == [gap], "the gaps stored before the crash are kept"
    client.delete(f"/api/live/sessions/{s['id']}/stream")
