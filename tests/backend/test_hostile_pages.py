"""Issue 10 section 2 through HTTP: a foreign Host (DNS rebinding), a foreign page's requests
and WebSockets (CSRF, cross-site WebSocket hijacking), the security headers, the viser servers'
own ports, and /api/health's data directory. A real uvicorn server on 127.0.0.1, real
httpx and websockets clients sending the headers a browser would (the real browser's attacks
are tests/frontend/test_hostile_pages.py)."""

from __future__ import annotations

import socket
import subprocess
import time

import httpx
import numpy as np
import pytest
import websockets.exceptions
import websockets.sync.client
from backend_testkit import make_dump
from server_testkit import REPO, ServerThread, admin_session, mrec_cmd, stop_process

from backend.api.origins import normalize_origin, split_host
from backend.settings import load_settings

FOREIGN = "http://127.0.0.1:9"  # another port on this machine: another origin


def _upload(client, headers=None):
    return client.post(
        "/api/dumps",
        files={"file": ("d.bin", make_dump(serial=1001), "application/octet-stream")},
        headers=headers or {},
    )


def _refused_handshake(url: str, **kwargs) -> int:
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        with websockets.sync.client.connect(url, open_timeout=60, **kwargs):
            pass
    return refused.value.response.status_code


# --- DNS rebinding -----------------------------------------------------------------------


def test_a_host_header_not_configured_is_refused_everywhere(server, client):
    for path in ("/", "/api/health", "/api/recordings", "/viewer/", "/js/app.js"):
        r = client.get(path, headers={"Host": "rebind.example:8000"})
        assert r.status_code == 400, (path, r.status_code)
        error = r.json()["error"]
        assert error["code"] == "host_not_allowed" and "--allowed-host" in error["message"]
    r = _upload(client, {"Host": "rebind.example"})
    assert r.status_code == 400
    assert client.get("/api/dumps").json() == [], "nothing was stored"
    status = _refused_handshake(server.ws_url + "/api/live/ws", additional_headers={"Host": "rebind.example"})
    assert status == 400


def test_loopback_names_and_the_bound_host_are_answered(server, client):
    for host in (f"127.0.0.1:{server.port}", f"localhost:{server.port}", f"[::1]:{server.port}", "LOCALHOST."):
        assert client.get("/api/health", headers={"Host": host}).status_code == 200, host


def test_an_allowed_host_setting_adds_a_name(tmp_path, monkeypatch):
    monkeypatch.setenv("MREC_ALLOWED_HOSTS", "mrec.example, lab-pc")
    settings = load_settings(tmp_path / "data", allowed_hosts=("recorder.local",))
    assert {"mrec.example", "lab-pc", "recorder.local", "127.0.0.1", "localhost", "::1"} <= set(settings.trusted_hosts)
    with ServerThread(settings) as srv, srv.client() as c:
        for host in ("mrec.example", "lab-pc:8000", "recorder.local"):
            assert c.get("/api/health", headers={"Host": host}).status_code == 200, host
        assert c.get("/api/health", headers={"Host": "other.example"}).status_code == 400


# --- CSRF ----------------------------------------------------------------------------------


def test_a_foreign_page_cannot_upload_or_change_anything(server, client):
    foreign_headers = [
        {"Origin": FOREIGN},
        {"Origin": "null"},  # a sandboxed frame or a file:// page
        {"Origin": f"http://localhost:{server.port + 1}"},
        {"Referer": FOREIGN + "/attack.html"},  # no Origin: the page's address says where it is
        {"Sec-Fetch-Site": "cross-site"},
        {"Sec-Fetch-Site": "same-site"},  # another port of this host is not this origin
    ]
    for headers in foreign_headers:
        r = _upload(client, headers)
        assert r.status_code == 403, (headers, r.text)
        error = r.json()["error"]
        assert error["code"] == "cross_origin" and "cross-site" in error["message"], error
    assert client.get("/api/dumps").json() == [], "nothing was stored"
    assert client.get("/api/jobs").json() == []

    dump = _upload(client).json()["dump"]  # no browser headers: curl, the CLI, a script
    board = dump["board_serial"]
    for method, path, body in [
        ("POST", f"/api/dumps/{dump['id']}/reprocess", None),
        ("PATCH", f"/api/boards/{board}", {"name": "pwned"}),
        ("PUT", f"/api/boards/{board}/calibration", {}),
        ("DELETE", "/api/viewer/sessions/x", None),
        ("POST", "/api/live/sessions", {"port": "socket://127.0.0.1:8204"}),
    ]:
        r = client.request(method, path, json=body, headers={"Origin": FOREIGN})
        assert r.status_code == 403 and r.json()["error"]["code"] == "cross_origin", (method, path, r.text)
    assert client.get(f"/api/boards/{board}").json()["name"] != "pwned"
    assert len(client.get("/api/jobs").json()) == 1, "no reprocess was queued"


def test_the_dashboard_itself_and_safe_reads_still_work(server, client):
    same = {"Origin": server.url, "Referer": server.url + "/#/", "Sec-Fetch-Site": "same-origin"}
    r = _upload(client, same)
    assert r.status_code in (200, 201), r.text
    r = client.post(f"/api/dumps/{r.json()['dump']['id']}/reprocess", headers=same)
    assert r.status_code in (200, 201, 202, 409), r.text
    # a foreign page may still *send* a GET (it cannot read the answer: no CORS header)
    r = client.get("/api/health", headers={"Origin": FOREIGN, "Sec-Fetch-Site": "cross-site"})
    assert r.status_code == 200 and "access-control-allow-origin" not in r.headers


def test_a_configured_origin_may_change_things(tmp_path):
    settings = load_settings(tmp_path / "data", allowed_origins=("https://mrec.example",))
    with ServerThread(settings) as srv, srv.client() as c:
        assert _upload(c, {"Origin": "https://mrec.example"}).status_code in (200, 201)
        assert _upload(c, {"Origin": "https://mrec.example:443"}).status_code in (200, 201)
        assert _upload(c, {"Origin": "https://evil.example"}).status_code == 403


def test_behind_a_reverse_proxy_the_public_origin_matches_the_forwarded_host(server, client):
    """A proxy that passes `Host: mrec.example` (no port) serves pages from https://mrec.example."""
    settings_hosts = {"Host": f"127.0.0.1:{server.port}"}
    assert _upload(client, {**settings_hosts, "Origin": server.url}).status_code in (200, 201)
    # and a Host without a port does not match a page on another port
    r = _upload(client, {"Host": "localhost", "Origin": "http://localhost:9999"})
    assert r.status_code == 403


def test_origin_parsing():
    assert split_host("[::1]:8000") == ("::1", 8000)
    assert split_host("LocalHost.:80") == ("localhost", 80)
    assert split_host("example") == ("example", None)
    assert normalize_origin("http://127.0.0.1") == "http://127.0.0.1:80"
    assert normalize_origin("HTTPS://Mrec.Example") == "https://mrec.example:443"
    assert normalize_origin("http://[::1]:8000") == "http://[::1]:8000"
    assert normalize_origin("null") is None and normalize_origin("file:///x") is None


# --- Cross-site WebSocket hijacking ----------------------------------------------------------


@pytest.mark.parametrize("path", ["/api/live/ws", "/viewer/ws/any-token", "/api/viewer/sessions/any/cursor"])
def test_a_foreign_page_cannot_open_a_websocket(server, path):
    for origin in (FOREIGN, "null", f"http://localhost:{server.port + 1}"):
        assert _refused_handshake(server.ws_url + path, origin=origin) == 403, (path, origin)


def test_the_dashboard_and_scripts_open_the_live_socket(server):
    localhost = f"localhost:{server.port}"  # the dashboard opened as http://localhost:PORT/
    signed_in = server.ws_headers  # the session cookie (accounts, docs/security.md)
    for kwargs in (
        {"origin": server.url, "additional_headers": signed_in},
        {"origin": f"http://{localhost}", "additional_headers": {"Host": localhost, **signed_in}},
        {"additional_headers": signed_in},
    ):
        with websockets.sync.client.connect(server.ws_url + "/api/live/ws", open_timeout=60, **kwargs) as ws:
            assert '"sessions"' in ws.recv(timeout=60)


# --- Security headers ------------------------------------------------------------------------


def _csp(response) -> dict[str, str]:
    policy = response.headers["content-security-policy"]
    return {d.split()[0]: d.partition(" ")[2] for d in (p.strip() for p in policy.split(";")) if d}


@pytest.mark.parametrize("path", ["/", "/live.html", "/js/app.js", "/api/health", "/api/nope", "/openapi.json"])
def test_every_answer_carries_the_security_headers(client, path):
    r = client.get(path)
    csp = _csp(r)
    assert csp["default-src"] == "'self'" and csp["script-src"] == "'self'" and csp["style-src"] == "'self'"
    assert csp["object-src"] == "'none'" and csp["base-uri"] == "'self'" and csp["frame-ancestors"] == "'self'"
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["referrer-policy"] == "same-origin"
    assert r.headers["cross-origin-resource-policy"] == "same-origin"


def test_refusals_carry_the_headers_too(client):
    r = client.get("/", headers={"Host": "rebind.example"})
    assert r.status_code == 400 and "frame-ancestors 'self'" in r.headers["content-security-policy"]


def test_the_viser_page_allows_exactly_its_own_scripts(client):
    from backend.viewer.client import _inline_script_hashes, client_page

    r = client.get("/viewer/")
    csp = _csp(r)
    hashes = _inline_script_hashes(client_page().decode())
    assert len(hashes) == 2 and all(h in csp["script-src"] for h in hashes)
    assert "'unsafe-inline'" not in csp["script-src"] and "http" not in r.headers["content-security-policy"]
    assert csp["frame-ancestors"] == "'self'" and csp["object-src"] == "'none'" and csp["default-src"] == "'self'"


# --- The viser servers' own ports -----------------------------------------------------------


def _track():
    from backend.viewer import Track

    t = np.linspace(0.0, 10.0, 11)
    z = np.zeros_like(t)
    return Track(t_s=t, east_m=t, north_m=z, up_m=z, speed_mps=z + 1, roll_deg=z, pitch_deg=z, heading_deg=z)


def test_a_viser_port_refuses_direct_connections_and_the_relay_works(server):
    import viser

    from backend.viewer import RecordingScene

    session = server.hub.create("test", lambda s: RecordingScene(s, _track()))
    direct = f"127.0.0.1:{session.port}"
    r = httpx.get(f"http://{direct}/", timeout=60)
    assert r.status_code == 403, "viser's page is not served on its own port"
    protocol = f"viser-v{viser.__version__}"
    assert _refused_handshake(f"ws://{direct}/", subprotocols=[protocol]) == 403
    wrong = {"X-Mrec-Relay-Key": "guessed"}
    assert _refused_handshake(f"ws://{direct}/", subprotocols=[protocol], additional_headers=wrong) == 403
    # through the app's relay, with the session's token: viser's scene messages arrive
    with websockets.sync.client.connect(
        f"{server.ws_url}/viewer/ws/{session.token}",
        subprotocols=[protocol],
        open_timeout=60,
        max_size=None,
        additional_headers=server.ws_headers,
    ) as ws:
        assert isinstance(ws.recv(timeout=60), bytes)


# --- /api/health ----------------------------------------------------------------------------


def test_health_does_not_show_the_data_directory(server, client, settings):
    r = client.get("/api/health")
    body = r.json()
    assert "data_dir" not in body
    assert str(settings.data_dir) not in r.text and str(settings.data_dir.parent) not in r.text
    assert body["disk_free_bytes"] > 0 and "queued_jobs" in body and "workers" in body


# --- mrec serve's options ---------------------------------------------------------------------


def test_mrec_serve_takes_allowed_hosts_and_origins(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    args = ["--allowed-host", "lab-pc", "--allowed-origin", "https://mrec.example"]
    cookies = admin_session(load_settings(tmp_path / "d"))  # an admin's session in that data directory
    proc = subprocess.Popen(
        mrec_cmd("serve", "--port", str(port), "--workers", "0", "--data-dir", str(tmp_path / "d"), *args),
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30, cookies=cookies) as c:
            for _ in range(1200):  # a guard against a hang, not a timing requirement
                assert proc.poll() is None, proc.stderr.read()
                try:
                    c.get("/api/health")
                    break
                except httpx.TransportError:
                    time.sleep(0.1)
            assert c.get("/api/health", headers={"Host": "lab-pc:8000"}).status_code == 200
            assert c.get("/api/health", headers={"Host": "other-pc"}).status_code == 400
            assert _upload(c, {"Host": "lab-pc", "Origin": "https://mrec.example"}).status_code in (200, 201)
            assert _upload(c, {"Origin": "https://other.example"}).status_code == 403
    finally:
        assert stop_process(proc) == 0, proc.stderr.read()
