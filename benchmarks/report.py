"""How long the trip report takes: the full-length transport-events trip (2 h 23 min, 30
segments, 30 events with bursts), stored and fused as the service does, then its PDF made by
the use case (`GET /api/dumps/{id}/report.pdf` and `mrec report` call it) several times.

    .venv/bin/python benchmarks/report.py [--scale 1.0] [--runs 5]

Prints wall and CPU seconds per report (median), the parts (content, figures, typesetting are
timed by profiling one run), the page count and the PDF's size.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import platform
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "tests" / "backend")]

from backend_testkit import process_queue  # noqa: E402

import simulator  # noqa: E402
from backend.application import Application  # noqa: E402
from backend.permissions import Actor  # noqa: E402
from backend.settings import load_settings  # noqa: E402
from backend.usecases import dumps, reports  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scale", type=float, default=1.0, help="the trip's duration scale")
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        settings = load_settings(Path(tmp))
        app = Application(settings)
        image = simulator.simulate("transport-events", seed=1, duration_scale=args.scale).image()
        dump_id = dumps.accept_bytes(app, Actor.cli(), image, filename="box.bin", source="upload").dump["id"]
        process_queue(settings)
        actor = Actor.cli()
        reports.trip_report_pdf(app, actor, dump_id)  # warm: imports, fonts, time zone polygons
        wall, cpu = [], []
        for _ in range(args.runs):
            t0, c0 = time.perf_counter(), time.process_time()
            pdf = reports.trip_report_pdf(app, actor, dump_id)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        prof = cProfile.Profile()
        prof.enable()
        reports.trip_report_pdf(app, actor, dump_id)
        prof.disable()
        out = io.StringIO()
        stats = pstats.Stats(prof, stream=out)
        parts = {}
        for (file, _, name), row in stats.stats.items():  # cumulative time of the three stages
            if name in ("build", "trip_map", "trip_charts", "burst_chart", "typeset", "_series", "dump_trip"):
                parts[name] = parts.get(name, 0.0) + row[3]
        import pypdf

        pages = len(pypdf.PdfReader(io.BytesIO(pdf)).pages)
        app.close()
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.1f}; python {platform.python_version()}"
    )
    print(
        f"trip: transport-events x{args.scale:g}, dump {len(image):,} bytes; report: {pages} pages, {len(pdf):,} bytes"
    )
    print(
        f"report: median {statistics.median(wall):.2f} s wall, {statistics.median(cpu):.2f} s CPU over {args.runs} runs"
    )
    for name, seconds in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"  {name:<12} {seconds:6.2f} s (cumulative, one profiled run)")


if __name__ == "__main__":
    main()
