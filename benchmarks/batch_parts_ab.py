"""Before/after speed of the batch path's two changed parts, interleaved in one process (issue 13.3).

Pass 1: `forward` (every state and covariance stored) against `forward_frame` (the quasi-inertial
frame and the flags only). The zero-phase average: the numpy/scipy form (kept in
tests/fusion/test_batch_speed.py as the reference) against the compiled `centred_average`.
Runs alternate A B A B on the synthetic recording of benchmarks/fusion_speed.py; the best and
median wall and CPU (time.process_time) time of each are printed.

Run: .venv/bin/python benchmarks/batch_parts_ab.py [ROUNDS]
"""

import os
import statistics
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "fusion"))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fusion_speed
import numpy as np
from test_batch_speed import numpy_centred_average

from fusion.attitude import FORWARD_STORED, G0, FilterParams, forward, forward_arrays, forward_frame, new_state
from fusion.estimation import centred_average

n, rate = 360_000, 100.0
t, w, acc, mag, _ = fusion_speed.recording(n, rate)
y = np.ascontiguousarray(acc / G0)
gps = np.full(n, np.nan)
ground = np.ones(n)
mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
course = np.full((n, 2), np.nan)
prm = FilterParams().record()
out = forward_arrays(n)


def p1_old():
    forward(t, w, y, mag, gps, ground, course, mref, prm, *(out[k] for k in FORWARD_STORED), *new_state())


def p1_new():
    forward_frame(t, w, y, mag, gps, ground, course, mref, prm, out["flags"], out["qgs"], *new_state())


p1_old()
p1_new()
qg = out["qgs"].copy()


def ca_old():
    numpy_centred_average(t, y, qg, 3.0)


def ca_new():
    centred_average(t, y, qg, 3.0)


ca_old()
ca_new()
rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 9
print(f"{n:,} samples at {rate:g} Hz, {rounds} rounds interleaved; load {os.getloadavg()[0]:.1f}")
for name, a, b in (("pass 1", p1_old, p1_new), ("zero-phase average", ca_old, ca_new)):
    ra, rb = [], []
    for _ in range(rounds):
        for f, r in ((a, ra), (b, rb)):
            c0 = time.process_time()
            t0 = time.perf_counter()
            f()
            r.append((time.perf_counter() - t0, time.process_time() - c0))
    for k, clock in enumerate(("wall", "CPU")):
        ma, mb = statistics.median(x[k] for x in ra), statistics.median(x[k] for x in rb)
        print(
            f"| {name} | {clock} | {min(x[k] for x in ra) * 1e3:.0f} ms | {ma * 1e3:.0f} ms | {min(x[k] for x in rb) * 1e3:.0f} ms | {mb * 1e3:.0f} ms | {ma / mb:.2f}x |",
            flush=True,
        )
print(f"load after {os.getloadavg()[0]:.1f}")
