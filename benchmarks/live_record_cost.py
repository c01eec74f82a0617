"""Where a live record's server CPU goes, stage by stage, in one process (docs/benchmarks/live.md).

The stages of backend/live (docs/live.md, "The data path") on the same 3000 records of a rocking,
moving board at 100 Hz with 1 Hz fixes (tests/fusion/test_live_fuser.py makes them): the tick
ledger, conversion and fusion (`LiveFuser.push_many`) a record at a time and in the batches the
worker takes off its queue, the rows for browsers and their JSON (`SamplesMessage`, serialised once
for every subscriber), and the recorder's columns for a chunk. CPU seconds (time.process_time), so
other processes' load shows only through shared caches; the link's frame decoding and the SQLite
commit are measured by benchmarks/serial_host_cost.py and benchmarks/service_cpu.py.
Run: .venv/bin/python benchmarks/live_record_cost.py
"""

from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "fusion"))

import numpy as np  # noqa: E402

from backend.live.messages import SamplesMessage  # noqa: E402
from backend.live.stream import WIRE_FIELDS, _num  # noqa: E402
from fusion.columns import FUSED_COLUMNS  # noqa: E402
from fusion.stream import LiveFuser  # noqa: E402
from ingest.record_counter import TickLedger  # noqa: E402

N = 3000
RATE_HZ = 100.0
BATCHES = (1, 2, 10, 50)  # a record alone, the 20 ms window at 100 Hz, a worker behind its queue


def _records():
    import test_live_fuser

    test_live_fuser.RATE = RATE_HZ
    sensors, fixes = test_live_fuser._records(N, np.random.default_rng(1))
    return sensors, fixes, (sensors["tick"] - sensors["tick"][0]) / RATE_HZ


def _fused(sensors, fixes, t, batch: int) -> tuple[float, list[dict]]:
    fuser = LiveFuser(board_serial=77, rate_hz=RATE_HZ, start_utc_ms=int(time.time() * 1000))
    fuser.push_many(t[:1], sensors[:1], [fixes.get(0)])  # the compiled filter loaded before timing
    rows, t0 = [], time.process_time()
    for a in range(1, N, batch):
        idx = list(range(a, min(N, a + batch)))
        rows += fuser.push_many(t[idx], sensors[idx], [fixes.get(k) for k in idx])
    return (time.process_time() - t0) / (N - 1), rows


def _wire(rows: list[dict], batch: int) -> float:
    t0 = time.process_time()
    for a in range(0, len(rows), batch):
        wires = []
        for row in rows[a : a + batch]:
            w = {k: _num(row[k]) for k in WIRE_FIELDS}
            w["tick"] = 0
            wires.append(w)
        SamplesMessage(session="s1", rows=wires).to_json()
    return (time.process_time() - t0) / len(rows)


def _recorder_columns(rows: list[dict]) -> float:
    t0 = time.process_time()
    for a in range(0, len(rows), 250):
        chunk = rows[a : a + 250]
        {name: np.array([r.get(name, np.nan) for r in chunk], dtype=np.float64) for name in FUSED_COLUMNS}
    return (time.process_time() - t0) / len(rows)


def _best_us(f, calls: int) -> float:
    """CPU µs per call of f, best of 5 runs of `calls` (the least disturbed by the machine's load)."""
    best = math.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(calls):
            f()
        best = min(best, time.process_time() - t0)
    return 1e6 * best / calls


def _steps_side_by_side(sensors) -> list[str]:
    """The compiled steps against the numpy code they replace, alternated in this process on the
    same input (so the machine's load falls on both): a call of 2 records' conversion, and one
    record's airspeed."""
    from fusion import airdata
    from fusion.calibration import Calibration
    from fusion.live_kernel import LiveCounts

    cal = Calibration.identity(77)
    counts, two = LiveCounts(cal), sensors[:2]
    counts.convert(two)  # loaded from numba's cache before timing

    def numpy_airspeed():
        temp = airdata.air_temperature_c(20.0, 95_000.0)
        return float(airdata.floored_airspeed_mps(40.0, 95_000.0, temp, 2.0))

    pairs = [
        ("conversion of 2 records", lambda: cal.apply_counts(two), lambda: counts.convert(two)),
        (
            "airspeed of 1 record",
            numpy_airspeed,
            lambda: airdata.floored_airspeed_of_one_mps(40.0, 95_000.0, 20.0, 2.0),
        ),
    ]
    lines = ["| step | numpy (before) | compiled or plain floats (now) |", "|---|---:|---:|"]
    for name, before, now in pairs:
        b, a = [], []
        for _ in range(3):
            b.append(_best_us(before, 500))
            a.append(_best_us(now, 500))
        lines.append(f"| {name} | {min(b):.1f} µs | {min(a):.1f} µs |")
    return lines


def _ledger(sensors) -> float:
    ledger, t0 = TickLedger(), time.process_time()
    for tick in sensors["tick"].tolist():
        ledger.accept(tick)
    return (time.process_time() - t0) / N


def main() -> None:
    sensors, fixes, t = _records()
    print(
        f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f}; CPU per record, {N} records at {RATE_HZ:g} Hz"
    )
    print("| stage | " + " | ".join(f"batch of {b}" for b in BATCHES) + " |")
    print("|---|" + "---:|" * len(BATCHES))
    fused = {b: _fused(sensors, fixes, t, b) for b in BATCHES}
    rows = fused[1][1]
    blank = " |" * (len(BATCHES) - 1)
    print(f"| tick ledger | {1e6 * _ledger(sensors):.1f} µs |{blank}")
    print(
        "| conversion + fusion (`LiveFuser.push_many`) | "
        + " | ".join(f"{1e6 * fused[b][0]:.0f} µs" for b in BATCHES)
        + " |"
    )
    print("| rows for browsers + JSON once | " + " | ".join(f"{1e6 * _wire(rows, b):.0f} µs" for b in BATCHES) + " |")
    print(f"| recorder columns (chunks of 250) | {1e6 * _recorder_columns(rows):.1f} µs |{blank}")
    print()
    print("\n".join(_steps_side_by_side(sensors)))


if __name__ == "__main__":
    main()
