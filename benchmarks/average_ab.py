"""Before/after speed and numbers of the batch's zero-phase average alone, interleaved in one process.

`centred_average` of another commit (`git show REF:fusion/estimation.py`, loaded as its own module
and compiled beside today's) and today's run in turns A B A B on pass 1's frame over the synthetic
recording of benchmarks/fusion_speed.py (1 h at 100 Hz), second order as the batch runs it. First
both are compared bit for bit on it and on a tumbling force with missing samples and a cut, first
and second order. Prints the best and median CPU (time.process_time) and wall time of each.

Run: .venv/bin/python benchmarks/average_ab.py [--before REF] [--rounds N]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "fusion"))

import fusion_speed  # noqa: E402
import numpy as np  # noqa: E402
from git_revision import module_at  # noqa: E402
from test_batch_speed import _tumbling  # noqa: E402

from fusion import estimation  # noqa: E402
from fusion.attitude import G0, FilterParams, forward_frame, new_state  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", default="main", help="git ref of fusion/estimation.py to compare with")
    ap.add_argument("--rounds", type=int, default=9)
    args = ap.parse_args()
    before = module_at(args.before, "fusion/estimation.py", "estimation_before")
    t, y, q = _tumbling()
    y_gaps = y.copy()
    y_gaps[:5] = np.nan
    cut = np.zeros(t.shape[0], bool)
    cut[1800] = True
    same = all(
        np.array_equal(
            before.centred_average(t, yy, q, 3.0, brk, order),
            estimation.centred_average(t, yy, q, 3.0, brk, order),
            equal_nan=True,
        )
        for order in (1, 2)
        for brk in (None, cut)
        for yy in (y, y_gaps)
    )
    n = 360_000
    t, w, acc, mag, _ = fusion_speed.recording(n, 100.0)
    y = np.ascontiguousarray(acc / G0)
    flags, qgs = np.zeros(n, dtype=np.int64), np.zeros((n, 4))
    gps, ground, mref = np.full(n, np.nan), np.ones(n), np.tile([np.nan, np.nan, 0.0], (n, 1))
    course = np.full((n, 2), np.nan)
    forward_frame(t, w, y, mag, gps, ground, course, mref, FilterParams().record(), flags, qgs, *new_state())
    a = before.centred_average(t, y, qgs, 3.0, None, 2)
    b = estimation.centred_average(t, y, qgs, 3.0, None, 2)
    same = same and np.array_equal(a, b, equal_nan=True)
    print(
        f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average {os.getloadavg()[0]:.1f}; "
        f"{n:,} samples at 100 Hz, {args.rounds} rounds interleaved, before = {args.before}; "
        f"outputs {'bit for bit the same' if same else 'DIFFERENT'}"
    )
    runs: dict[str, list[tuple[float, float]]] = {"before": [], "after": []}
    for _ in range(args.rounds):
        for name, mod in (("before", before), ("after", estimation)):
            c0, t0 = time.process_time(), time.perf_counter()
            mod.centred_average(t, y, qgs, 3.0, None, 2)
            runs[name].append((time.process_time() - c0, time.perf_counter() - t0))
    print("| clock | before best | before median | after best | after median | before/after median |")
    print("|---|---:|---:|---:|---:|---:|")
    for k, clock in enumerate(("CPU", "wall")):
        mb, ma = (statistics.median(r[k] for r in runs[name]) for name in ("before", "after"))
        print(
            f"| {clock} | {min(r[k] for r in runs['before']) * 1e3:.1f} ms | {mb * 1e3:.1f} ms | "
            f"{min(r[k] for r in runs['after']) * 1e3:.1f} ms | {ma * 1e3:.1f} ms | {mb / ma:.2f}x |"
        )
    print(f"load average after {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
