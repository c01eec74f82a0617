"""The 3D view through the backend: sessions over HTTP, the cursor moving the model, and
the WebSocket relay to viser, against a real server, worker and SQLite file."""

from __future__ import annotations

import asyncio
import json

import msgspec
import numpy as np
import pytest
import viser
import websockets
import websockets.asyncio.client
import zstandard
from frontend_testkit import run_async, upload, wait_job
from server_testkit import ServerThread, WorkerProcess

from backend.settings import load_settings
from backend.viewer import RecordingScene


@pytest.fixture(scope="module")
def stack(tmp_path_factory, dump_image):
    """One server, worker and fused dump for this module's tests (fusing once keeps them quick)."""
    data_dir = tmp_path_factory.mktemp("viewer-api")
    worker = WorkerProcess(data_dir, keep_output=False)
    try:
        with ServerThread(load_settings(data_dir)) as srv, srv.client() as c:
            body = upload(c, dump_image)
            job = wait_job(c, body["job"]["id"], worker)
            assert job["state"] == "done", job
            recs = [c.get(f"/api/recordings/{i}").json() for i in job["result"]["recording_ids"]]
            moving = max(recs, key=lambda r: r["summary"].get("distance_m") or 0.0)
            yield srv, c, moving["id"]
    finally:
        worker.stop()


@pytest.fixture
def server(stack):
    return stack[0]


@pytest.fixture
def client(stack):
    return stack[1]


@pytest.fixture
def recording_id(stack) -> int:
    return stack[2]


def test_session_builds_the_scene_and_the_cursor_moves_the_model(server, client, recording_id):
    r = client.post("/api/viewer/sessions", json={"recording_id": recording_id})
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["t_end_s"] > info["t_start_s"]
    assert info["speed_max_mps"] >= info["speed_min_mps"]
    session = server.hub.get(info["token"])
    scene = session.server.scene
    assert scene.get_handle_by_name(RecordingScene.TRAJECTORY) is not None
    vehicle = scene.get_handle_by_name(RecordingScene.VEHICLE)
    assert vehicle is not None and scene.get_handle_by_name(RecordingScene.MODEL) is not None

    a = client.put(f"/api/viewer/sessions/{info['token']}/cursor", json={"t_s": info["t_start_s"]}).json()
    np.testing.assert_allclose(vehicle.position, a["position_m"])
    b = client.put(f"/api/viewer/sessions/{info['token']}/cursor", json={"t_s": info["t_end_s"]}).json()
    np.testing.assert_allclose(vehicle.position, b["position_m"])
    np.testing.assert_allclose(vehicle.wxyz, b["wxyz"])
    assert not np.allclose(a["position_m"], b["position_m"])

    assert client.delete(f"/api/viewer/sessions/{info['token']}").status_code == 204
    with pytest.raises(KeyError):
        server.hub.get(info["token"])
    assert client.put(f"/api/viewer/sessions/{info['token']}/cursor", json={"t_s": 1}).status_code == 404


def test_the_struck_face_is_highlighted_through_the_api(server, client, recording_id):
    info = client.post("/api/viewer/sessions", json={"recording_id": recording_id}).json()
    url = f"/api/viewer/sessions/{info['token']}/highlight"
    scene = server.hub.get(info["token"]).scene
    try:
        r = client.put(url, json={"face": "bottom (-Z)"})
        assert r.status_code == 200 and r.json() == {"face": "bottom (-Z)"}
        assert scene.highlighted_face == "bottom (-Z)"
        assert scene.server.scene.get_handle_by_name(RecordingScene.HIGHLIGHT) is not None
        bad = client.put(url, json={"face": "sideways"})
        assert bad.status_code == 422 and "not a face" in bad.json()["error"]["message"]
        assert scene.highlighted_face == "bottom (-Z)"  # a refused name changes nothing
        assert client.put(url, json={"face": None}).json() == {"face": None}
        assert scene.highlighted_face is None
    finally:
        client.delete(f"/api/viewer/sessions/{info['token']}")
    assert client.put(url, json={"face": "+X"}).status_code == 404


def test_focus_brings_the_camera_to_the_model_along_its_line_of_sight(server, client, recording_id):
    from backend.viewer.scene import FOCUS_DISTANCE_MODEL_LENGTHS

    info = client.post("/api/viewer/sessions", json={"recording_id": recording_id}).json()
    try:
        scene = server.hub.get(info["token"]).scene
        cam = scene.server.initial_camera
        sight = np.asarray(cam.position) - np.asarray(cam.look_at)
        t_mid = (info["t_start_s"] + info["t_end_s"]) / 2
        r = client.put(f"/api/viewer/sessions/{info['token']}/cursor", json={"t_s": t_mid, "focus": True})
        assert r.status_code == 200, r.text
        np.testing.assert_allclose(cam.look_at, r.json()["position_m"], atol=1e-6)
        np.testing.assert_allclose(scene.focused_on_m, r.json()["position_m"], atol=1e-6)
        now = np.asarray(cam.position) - np.asarray(cam.look_at)
        assert np.linalg.norm(now) == pytest.approx(scene.model_length_m * FOCUS_DISTANCE_MODEL_LENGTHS)
        np.testing.assert_allclose(now / np.linalg.norm(now), sight / np.linalg.norm(sight), atol=1e-6)
        assert np.linalg.norm(sight) == pytest.approx(scene.overview_distance_m)
        assert np.linalg.norm(now) < 0.6 * np.linalg.norm(sight)  # closer than the first view of the whole track
        # without focus the camera stays where it is
        before = np.asarray(cam.position).copy()
        client.put(f"/api/viewer/sessions/{info['token']}/cursor", json={"t_s": info["t_end_s"]})
        np.testing.assert_allclose(cam.position, before)
    finally:
        client.delete(f"/api/viewer/sessions/{info['token']}")


def test_unknown_recording_is_a_404_with_words(client):
    r = client.post("/api/viewer/sessions", json={"recording_id": 999})
    assert r.status_code == 404
    assert "999" in r.json()["error"]["message"]


def test_a_recording_id_beyond_sqlite_integers_is_a_422_not_a_500(client):
    r = client.post("/api/viewer/sessions", json={"recording_id": 2**70})
    assert r.status_code == 422
    assert "error" in r.json()


def test_viser_client_page_is_served_on_our_origin(client):
    r = client.get("/viewer/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "<html" in r.text[:200].lower() and len(r.content) > 100_000


def _decode(frame: bytes) -> dict:
    """viser 1.1.1's frame: decompressed and compressed sizes (u64 each), zstd msgpack, raw buffers."""
    n_inner = int.from_bytes(frame[0:8], "little")
    n_comp = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16 : 16 + n_comp], max_output_size=n_inner)
    return msgspec.msgpack.decode(inner)


def test_relay_carries_viser_messages_and_the_cursor_socket_moves_the_model(server, client, recording_id):
    info = client.post("/api/viewer/sessions", json={"recording_id": recording_id}).json()
    session = server.hub.get(info["token"])
    vehicle = session.server.scene.get_handle_by_name(RecordingScene.VEHICLE)
    ws_base = server.url.replace("http://", "ws://")

    async def go():
        sub = f"viser-v{viser.__version__}"
        async with websockets.asyncio.client.connect(
            ws_base + info["ws_path"], subprotocols=[sub], max_size=None, additional_headers=server.ws_headers
        ) as ws:
            assert ws.subprotocol == sub
            names: set[str] = set()
            themes: list[dict] = []
            while RecordingScene.TRAJECTORY not in names or not themes:  # the backlog is replayed to a new client
                frame = await ws.recv()
                if isinstance(frame, bytes):
                    for message in _decode(frame)["messages"]:
                        if not isinstance(message, dict):
                            continue
                        if isinstance(message.get("name"), str):
                            names.add(message["name"])
                        if message.get("type") == "ThemeConfigurationMessage":
                            themes.append(message)
            assert {RecordingScene.VEHICLE, RecordingScene.MODEL} <= names
            # viser's Share button would call an outside service: the client is told to hide it.
            assert themes[-1]["show_share_button"] is False
        async with websockets.asyncio.client.connect(
            ws_base + info["cursor_ws_path"], additional_headers=server.ws_headers
        ) as cur:
            target = info["t_end_s"] - 1.0
            await cur.send(json.dumps({"t_s": target}))
            expected, _ = session.scene.track.pose_at(target)
            while not np.allclose(vehicle.position, expected):
                await asyncio.sleep(0.02)
            assert session.scene.t_s == pytest.approx(target)
            await cur.send("not json")  # ignored, the socket stays usable
            await cur.send(json.dumps({"t_s": info["t_start_s"]}))
            start, _ = session.scene.track.pose_at(info["t_start_s"])
            while not np.allclose(vehicle.position, start):
                await asyncio.sleep(0.02)

    run_async(go)


def test_relay_refuses_an_unknown_session(server):
    async def go():
        async with websockets.asyncio.client.connect(
            server.url.replace("http://", "ws://") + "/viewer/ws/nope", additional_headers=server.ws_headers
        ) as ws:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as exc:
                await ws.recv()
            return exc.value.rcvd.code

    assert run_async(go) == 4404


def test_records_lost_in_a_damaged_page_show_as_a_gap(server, client, dump_image):
    from ingest.flash import PAGE_SIZE

    damaged = bytearray(dump_image)
    page = 10  # inside the first segment: one record lost (slots carry their own CRC)
    damaged[page * PAGE_SIZE + 40 : page * PAGE_SIZE + 60] = bytes(20)  # breaks the page CRC
    body = upload(client, bytes(damaged), name="damaged.bin")
    assert body["duplicate"] is False
    assert body["dump"]["parse_report"]["pages_corrupt"] >= 1
    job = wait_job(client, body["job"]["id"])
    assert job["state"] == "done", job
    infos = [
        client.post("/api/viewer/sessions", json={"recording_id": i}).json() for i in job["result"]["recording_ids"]
    ]
    gaps = [g for info in infos for g in info["gaps_s"]]
    assert gaps and all(b > a for a, b in gaps)
