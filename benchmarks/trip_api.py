"""The trip page's data: how long the API takes to answer a full dump's trip and events.

Issue 14 asks for the trip page of a full dump usable in under 1 s; the API's share is the
`GET /api/dumps/{id}/trip` answer (segments, legs, stops, events, idle spans, verdict and the
whole trip's map track in one response), read from the store, never detected on read.

Method: the demo's storage-box dump at full length (format 2 with its event bursts; the
scenario's board, calibrated on its cube session, fragile profile: the demo's ingest path),
fused and detected by the worker's code in this process (after the worker's warm-up, which
loads the gazetteer); then a real uvicorn server on
127.0.0.1 and an httpx client: N_CALLS requests of each endpoint after one warm-up, wall time
per request (median, max), response size, and CPU time of this process per request (server and
client share it). Also the detection time the worker stored (`detect_ms`).
Run: .venv/bin/python benchmarks/trip_api.py [--duration-scale X]   (results: docs/benchmarks/events.md)
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "backend")]

import httpx  # noqa: E402
from backend_testkit import process_queue  # noqa: E402
from server_testkit import ServerThread  # noqa: E402

from backend.application import Application  # noqa: E402
from backend.commands.demo import ingest_scenario  # noqa: E402
from backend.permissions import Actor  # noqa: E402
from backend.settings import load_settings  # noqa: E402
from backend.usecases.fusion import warm_up  # noqa: E402

N_CALLS = 20


def timed(client: httpx.Client, path: str, **params) -> tuple[list[float], float, int]:
    """(wall seconds per call, CPU seconds per call, bytes of the answer) over N_CALLS calls."""
    r = client.get(path, params=params)  # warm-up
    r.raise_for_status()
    walls = []
    cpu0 = time.process_time()
    for _ in range(N_CALLS):
        t0 = time.perf_counter()
        r = client.get(path, params=params)
        walls.append(time.perf_counter() - t0)
        r.raise_for_status()
    return walls, (time.process_time() - cpu0) / N_CALLS, len(r.content)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-scale", type=float, default=1.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data_dir = Path(tmp) / "data"
        data_dir.mkdir()
        settings = load_settings(data_dir, lease_s=120.0)
        application = Application(settings)
        t0 = time.perf_counter()
        try:
            res, sim, _ = ingest_scenario(application, Actor.system("bench"), "storage-box", 3, args.duration_scale)
        finally:
            application.close()
        t_sim = time.perf_counter() - t0
        t_warm = warm_up()  # what a worker does before it says it is ready (compile, gazetteer)
        t0 = time.perf_counter()
        process_queue(settings)
        t_fuse = time.perf_counter() - t0
        dump_id = res.dump["id"]
        records = sum(s.n_records for s in sim.segments)
        bursts = sum(len(s.bursts) for s in sim.segments)
        with ServerThread(settings) as srv, httpx.Client(base_url=srv.url, timeout=120) as client:
            trip = client.get(f"/api/dumps/{dump_id}/trip").json()
            rows = []
            for label, path, params in (
                ("GET /api/dumps/{id}/trip", f"/api/dumps/{dump_id}/trip", {}),
                ("GET /api/dumps/{id}/trip?profile=robust", f"/api/dumps/{dump_id}/trip", {"profile": "robust"}),
                ("GET /api/dumps/{id}/events", f"/api/dumps/{dump_id}/events", {}),
                ("GET /api/dumps/{id}/events.csv", f"/api/dumps/{dump_id}/events.csv", {}),
                ("GET /api/boards", "/api/boards", {}),
                ("GET /api/dumps", "/api/dumps", {}),
            ):
                walls, cpu, size = timed(client, path, **params)
                rows.append((label, statistics.median(walls), max(walls), cpu, size))
    load = os.getloadavg()
    print(
        f"# {datetime.now(UTC):%Y-%m-%d %H:%M} UTC; {platform.node()} {platform.machine()}, {os.cpu_count()} cores, "
        f"load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} (shared machine); Python {platform.python_version()}"
    )
    print(
        f"storage-box x{args.duration_scale:g}: {len(sim.segments)} segments, {records} records "
        f"({records / 5.0 / 3600:.2f} h at 5 Hz), {bursts} bursts; trip {trip['duration_s'] / 3600:.2f} h, "
        f"{len(trip['legs'])} legs, {len(trip['stops'])} stops, {len(trip['events'])} events, "
        f"track {trip['track']['n']} points"
    )
    print(
        f"simulate + calibrate: {t_sim:.1f} s; worker warm-up: {t_warm:.1f} s; "
        f"fuse + detect + store (worker code, in-process): {t_fuse:.1f} s"
    )
    print(f"detection in the worker (detect_ms): {trip['detect_ms'] / 1000:.2f} s wall")
    print()
    print(f"| request ({N_CALLS} calls) | median wall | max wall | CPU per call | answer |")
    print("|---|---|---|---|---|")
    for label, median, worst, cpu, size in rows:
        print(
            f"| {label} | {median * 1000:.0f} ms | {worst * 1000:.0f} ms | {cpu * 1000:.0f} ms | {size / 1024:.0f} KiB |"
        )


if __name__ == "__main__":
    main()
