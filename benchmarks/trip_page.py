"""How fast a long trip's page opens, and what it costs while nobody touches it.

The simulator's storage box at full length (about 4.4 h; the flash holds 4.5 h at 5 Hz) is uploaded
to a real server and fused and detected by a real `mrec worker`; then: the trip query
(`GET /api/dumps/{id}/trip`) and its size, the page's time in Chromium from navigation to the
map (basemap and legs), the time axis and the event table drawn, and the animation frames the
page asks for in 5 s of idling (Leaflet draws on change only: it should ask for none).

    .venv/bin/python benchmarks/trip_page.py [--scale 1.0]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "frontend"))

from frontend_testkit import upload, wait_job  # noqa: E402
from server_testkit import ServerThread, WorkerProcess  # noqa: E402

from backend.settings import load_settings  # noqa: E402

# usable: the legs on the map, the time axis and the event table are there (the basemap loads beside)
USABLE = """() => { const t = window.mrec && window.mrec.trip; return !!(t
  && document.querySelectorAll('.trip-map path.trip-leg').length
  && document.querySelector('[data-testid=trip-axis] svg')
  && document.querySelectorAll('#events-table tbody tr').length === t.data.events.length); }"""
BASEMAP = "() => !!(window.mrec && window.mrec.trip && window.mrec.trip.map.basemap)"
# the page's own marks, ms since navigation: trip drawn, basemap drawn (js/trip.js, js/tripmap.js)
MARKS = """() => Object.fromEntries(['mrec:trip-drawn', 'mrec:trip-basemap-drawn'].map(
  (n) => [n, Math.round(performance.getEntriesByName(n)[0]?.startTime ?? -1)]))"""

COUNT_FRAMES = """(() => { window.__frames = 0; const raf = window.requestAnimationFrame.bind(window);
  window.requestAnimationFrame = (cb) => { window.__frames++; return raf(cb); }; })();"""


def chromium_flags() -> tuple[str, list[str]]:
    """The Chromium binary and flags the browser tests use (tests/conftest.py)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("mrec_tests_conftest", REPO / "tests" / "conftest.py")
    suite = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(suite)
    return suite.CHROMIUM, suite.CHROMIUM_ARGS


def task_s(cdp) -> float:
    """The page's main-thread task time so far (Chrome's Performance.getMetrics TaskDuration, s)."""
    metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
    return metrics["TaskDuration"]


def main() -> None:
    from playwright.sync_api import sync_playwright

    from simulator import simulate

    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--scale", type=float, default=1.0, help="the storage box's duration scale (1: its full trip, about 4.4 h)"
    )
    args = ap.parse_args()
    out: dict[str, object] = {"scenario": "storage-box", "duration_scale": args.scale}
    image = simulate("storage-box", seed=1, duration_scale=args.scale).image()
    with tempfile.TemporaryDirectory() as tmp:
        worker = WorkerProcess(Path(tmp), keep_output=False)
        try:
            with (
                ServerThread(load_settings(Path(tmp), lease_s=30.0)) as srv,
                httpx.Client(base_url=srv.url, timeout=600) as c,
            ):
                t0 = time.perf_counter()
                body = upload(c, image, "storage-box.bin")
                assert wait_job(c, body["job"]["id"], worker)["state"] == "done"
                out["upload_to_trip_stored_s"] = round(time.perf_counter() - t0, 1)
                dump_id = body["dump"]["id"]
                times = []
                for _ in range(5):
                    t0 = time.perf_counter()
                    r = c.get(f"/api/dumps/{dump_id}/trip")
                    r.raise_for_status()
                    times.append(time.perf_counter() - t0)
                trip = r.json()
                out["trip_duration_h"] = round(trip["duration_s"] / 3600, 2)
                out["recorded_h"] = round(trip["recorded_s"] / 3600, 2)
                out.update(
                    segments=len(trip["segments"]),
                    legs=len(trip["legs"]),
                    stops=len(trip["stops"]),
                    events=len(trip["events"]),
                    track_points=trip["track"]["n"],
                    trip_json_kb=round(len(r.content) / 1024, 1),
                    trip_query_ms_median=round(statistics.median(times) * 1000, 1),
                    detect_ms_in_worker=trip["detect_ms"],
                )
                chromium, flags = chromium_flags()
                with sync_playwright() as pw:
                    browser = pw.chromium.launch(executable_path=chromium, headless=True, args=flags)
                    loads, basemaps, frames, cpu, basemap_cpu, marks = [], [], [], [], [], []
                    for _ in range(3):
                        page = browser.new_page(viewport={"width": 1280, "height": 900})
                        page.add_init_script(COUNT_FRAMES)
                        cdp = page.context.new_cdp_session(page)
                        cdp.send("Performance.enable")
                        t0 = time.perf_counter()
                        page.goto(f"{srv.url}/#/dumps/{dump_id}/trip")
                        page.wait_for_function(USABLE, timeout=120_000)
                        loads.append(time.perf_counter() - t0)
                        cpu.append(task_s(cdp))
                        page.wait_for_function(BASEMAP, timeout=120_000)
                        basemaps.append(time.perf_counter() - t0)
                        basemap_cpu.append(task_s(cdp))
                        marks.append(page.evaluate(MARKS))
                        page.wait_for_timeout(2000)  # let Leaflet's fit and the tooltips settle
                        before = page.evaluate("window.__frames")
                        page.wait_for_timeout(5000)
                        frames.append(page.evaluate("window.__frames") - before)
                        page.close()
                    browser.close()
                out["page_to_usable_ms_median"] = round(statistics.median(loads) * 1000, 1)
                out["page_to_usable_ms_all"] = [round(x * 1000) for x in loads]
                out["page_to_basemap_drawn_ms_median"] = round(statistics.median(basemaps) * 1000, 1)
                # the renderer's main-thread time (CPU, not wall clock: the wall clock on a shared,
                # loaded machine is mostly waiting for a core)
                out["page_marks_ms"] = marks
                out["main_thread_ms_to_usable_median"] = round(statistics.median(cpu) * 1000, 1)
                out["main_thread_ms_to_basemap_median"] = round(statistics.median(basemap_cpu) * 1000, 1)
                out["idle_animation_frames_in_5_s"] = frames
        finally:
            worker.stop()
            print(json.dumps(out, indent=2))  # what was measured, also when a step failed


if __name__ == "__main__":
    main()
