"""Helpers for the service tests: flash dumps built with the flash format's own writer,
uploads and jobs through the API (the server and workers are in tests/server_testkit)."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import httpx
import numpy as np

from ingest import hardware as hw
from ingest.flash import encode_image
from ingest.records import GPS_DTYPE, SENSOR_DTYPE, Segment, Trigger

REPO = Path(__file__).resolve().parents[2]


def make_segment(
    index: int,
    n: int,
    *,
    start_tick: int,
    rate_hz: float = 5.0,
    start_utc_ms: int = 1_765_000_000_000,
    seed: int = 0,
    lat0: float = 30.52,
    lon0: float = 114.36,
) -> Segment:
    """A board at rest, level, heading north, moving north at 10 m/s by GPS: simple, known truth."""
    rng = np.random.default_rng(seed)
    s = np.zeros(n, SENSOR_DTYPE)
    s["tick"] = start_tick + np.arange(n)
    for ax in ("gyro_x", "gyro_y", "gyro_z"):
        s[ax] = hw.rps_to_gyro_counts(rng.normal(0, 0.002, n))
    s["acc_x"] = hw.mps2_to_acc_counts(rng.normal(0, 0.02, n))
    s["acc_y"] = hw.mps2_to_acc_counts(rng.normal(0, 0.02, n))
    s["acc_z"] = hw.mps2_to_acc_counts(9.80665 + rng.normal(0, 0.02, n))
    s["acc_x2"] = s["acc_x"]
    s["mag_x"] = hw.ut_to_mag_counts(np.full(n, 30.0))
    s["mag_y"] = hw.ut_to_mag_counts(np.zeros(n))
    s["mag_z"] = hw.ut_to_mag_counts(np.full(n, -40.0))
    s["baro_adc"] = hw.pa_to_baro_adc(np.full(n, 100_000.0))
    s["diff_adc"] = hw.pa_to_diff_adc(np.zeros(n))
    s["board_temp"] = hw.c_to_board_temp_counts(np.full(n, 20.0))
    s["gyro_temp_x"] = s["gyro_temp_y"] = s["gyro_temp_z"] = hw.c_to_gyro_temp_counts(np.full(n, 25.0))
    step = int(round(rate_hz))
    k = np.arange(0, n, step)
    g = np.zeros(k.shape[0], GPS_DTYPE)
    g["tick"] = s["tick"][k]
    g["utc_ms"] = start_utc_ms + (k * 1000 / rate_hz).astype(np.int64)
    g["fix"] = 1
    g["sats"] = 9
    north_m = 10.0 * k / rate_hz
    g["lat_e7"] = np.round((lat0 + north_m / 111_320.0) * 1e7).astype(np.int32)
    g["lon_e7"] = int(round(lon0 * 1e7))
    g["alt_dm"] = 1000
    g["sog_cmps"] = 1000
    g["course_cdeg"] = 0
    g["hdop_c"] = 90
    return Segment(
        board_serial=0,
        format_version=1,
        segment_index=index,
        start_tick=start_tick,
        rate_hz=rate_hz,
        trigger=Trigger.MOTION,
        start_utc_ms=start_utc_ms,
        sensors=s,
        gps=g,
    )


def make_dump(serial: int = 1001, segments: tuple[int, ...] = (300, 200), seed: int = 0) -> bytes:
    """A flash image with one segment per entry of `segments` (records each)."""
    segs, tick, utc = [], 1000, 1_765_000_000_000
    for i, n in enumerate(segments):
        segs.append(make_segment(i, n, start_tick=tick, start_utc_ms=utc, seed=seed + i))
        tick += n + 50
        utc += int((n + 50) * 200)
    return encode_image(segs, serial)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def upload(client: httpx.Client, data: bytes, name: str = "dump.bin") -> httpx.Response:
    return client.post("/api/dumps", files={"file": (name, data, "application/octet-stream")})


def wait_job(client: httpx.Client, job_id: int, timeout_s: float = 120) -> dict:
    """Follow the job's server-sent events until it is done or failed."""
    deadline = time.monotonic() + timeout_s
    last = None
    with client.stream("GET", f"/api/jobs/{job_id}/events", timeout=timeout_s) as r:
        assert r.status_code == 200
        event = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                event = line[7:]
            elif line.startswith("data: ") and event == "job":
                import json

                last = json.loads(line[6:])
            elif line.startswith("data: ") and event == "end":
                return last
            if time.monotonic() > deadline:
                break
    raise AssertionError(f"job {job_id} did not finish: {last}")


def process_queue(settings) -> int:
    """Run the queued jobs to completion in this process (the same code `mrec worker` runs)."""
    from backend.worker import Worker

    w = Worker(settings)
    try:
        return w.run(once=True)
    finally:
        w.close()


# --- sweeping every route (tests/backend/test_permissions.py, test_accounts.py) -----------------

# A valid body or query for the endpoints that take one, so that validation (422) cannot answer
# before the check under test (the permission check, the sign-in).
ROUTE_BODIES = {
    ("PATCH", "/api/boards/{serial}"): {"name": "x"},
    ("PATCH", "/api/dumps/{dump_id}"): {"transport_profile": "fragile"},
    ("PUT", "/api/boards/{serial}/calibration"): {},
    ("POST", "/api/live/sessions"): {"port": "loop://"},
    ("POST", "/api/live/sessions/{session_id}/stream"): {"rate_hz": 10},
    ("POST", "/api/viewer/sessions"): {"recording_id": 1},
    ("PUT", "/api/viewer/sessions/{token}/cursor"): {"t_s": 0.0},
    ("PUT", "/api/viewer/sessions/{token}/highlight"): {"face": None},
    ("PUT", "/api/events/{event_id}/review"): {"reviewed": True, "note": ""},
    ("POST", "/api/session"): {"name": "admin", "password": "not the password"},
    ("PUT", "/api/fleets/{fleet_id}/members/{name}"): {"role": "viewer"},
    ("PATCH", "/api/fleets/{fleet_id}"): {"calibration_interval_days": 180},
    ("POST", "/api/tokens"): {"fleet_id": 1, "name": "station", "role": "viewer"},
    ("POST", "/api/shares"): {"kind": "recording", "target_id": 1},
}
ROUTE_QUERIES = {("GET", "/api/boards/{serial}/calibrations/compare"): {"a": 1, "b": 2}}


def all_routes(app) -> list:
    """Every route of the app, through the routers it includes."""
    out = []
    for r in app.routes:
        inner = getattr(r, "original_router", None)
        out += all_routes(inner) if inner is not None else [r]
    return out


def route_url(path: str) -> str:
    """A route's path with a value for each of its parameters."""
    for name, value in {
        "serial": "1001",
        "dump_id": "1",
        "recording_id": "1",
        "job_id": "1",
        "session_id": "s1",
        "token": "t",
        "segment_index": "0",
        "burst_index": "0",
        "event_id": "1",
        "version": "1",
        "fleet_id": "1",
        "name": "admin",
        "token_id": "1",
        "share_id": "1",
        "secret": "x" * 43,
        "rest": "nothing/here",
    }.items():
        path = path.replace("{" + name + "}", value).replace("{" + name + ":path}", value)
    return path


def route_request(client, method: str, path: str, bodies: dict | None = None):
    """One request to a route with a valid body or query where it takes one."""
    bodies = ROUTE_BODIES if bodies is None else bodies
    kwargs = {"json": bodies[(method, path)]} if (method, path) in bodies else {}
    if (method, path) in ROUTE_QUERIES:
        kwargs["params"] = ROUTE_QUERIES[(method, path)]
    if (method, path) == ("POST", "/api/dumps"):
        kwargs = {"files": {"file": ("d.bin", make_dump(serial=1001), "application/octet-stream")}}
    return client.request(method, route_url(path), **kwargs)
