"""Before/after speed of the attitude filter: two checkouts' kernels interleaved run by run.

On a shared machine the load moves by a factor of two within minutes, so two benchmark runs
minutes apart compare the load as much as the code. Here one worker process per checkout
compiles (or loads from its own numba cache) and keeps its filter warm; the workers then take
turns, one run each, A B A B ..., on the same synthetic recording as benchmarks/fusion_speed.py
(its `recording` and `kernel`, each checkout's own, so each calls its own filter API). Reported:
the best and the median of each, samples per second, and their ratio, by the wall clock and by
the CPU time of the worker (time.process_time: what the run cost, whatever else ran meanwhile).

The jobs: the kernel alone, `estimate` forward and batch, and the forward paths a CSV takes
(`fuse(smooth=False)`, `ChunkedFusion`: `mrec fuse --csv --forward-only`'s engine) on that recording
and on one standing still with the board's gyro noise (where the learnt figure moves each second).

Run: .venv/bin/python benchmarks/fusion_speed_ab.py BEFORE_DIR AFTER_DIR [--rounds 15]
(e.g. BEFORE_DIR an export of main: git archive main | tar -x -C /tmp/main)
"""

from __future__ import annotations

import argparse
import hashlib
import os
import statistics
import subprocess
import sys
import tempfile

WORKER = r"""
import os, sys, time
root = sys.argv[1]
sys.path[:0] = [root, os.path.join(root, "benchmarks")]
import fusion_speed
try:
    from fusion.estimation import estimate
except ImportError:  # before estimate had its own module
    from fusion.attitude import estimate
n, rate = int(sys.argv[2]), float(sys.argv[3])
t, w, acc, mag, _ = fusion_speed.recording(n, rate)
import math
import numpy as np
from fusion.chunked import ChunkedFusion
from fusion.pipeline import fuse
from fusion.samples import Samples
moving = Samples(t_s=t, gyro_rps=w, acc_mps2=acc, mag_ut=mag)
rng = np.random.default_rng(2)  # standing still with the board's gyro noise: the learnt figure moves each second
still = Samples(
    t_s=t,
    gyro_rps=rng.normal(0.0, math.radians(0.1) * math.sqrt(rate), (n, 3)),
    acc_mps2=np.array([0.0, 0.0, 9.80665]) + rng.normal(0.0, 0.01, (n, 3)),
    mag_ut=mag,
)
jobs = {
    "kernel": lambda: fusion_speed.kernel(t, w, acc, mag),
    "forward": lambda: estimate(t, w, acc, mag, smooth_pass=False),
    "batch": lambda: estimate(t, w, acc, mag, smooth_pass=True),
    # the forward paths a CSV takes (where the gyro's noise is learnt at rest, fusion.stillness.RestNoise)
    "fuse-forward": lambda: fuse(moving, smooth=False),
    "chunked": lambda: ChunkedFusion().push(moving),
    "fuse-forward-still": lambda: fuse(still, smooth=False),
    "chunked-still": lambda: ChunkedFusion().push(still),
}
for name in sys.argv[4].split(","):  # warm (compile or load) only what is asked for
    jobs[name]()
print("ready", flush=True)
for line in sys.stdin:
    job = jobs[line.strip()]
    t0, c0 = time.perf_counter(), time.process_time()
    job()
    print(time.perf_counter() - t0, time.process_time() - c0, flush=True)
"""


def start(root: str, n: int, rate: float, cache: str, jobs: str) -> subprocess.Popen:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    proc = subprocess.Popen(
        [sys.executable, "-c", WORKER, os.path.abspath(root), str(n), str(rate), jobs],
        env=env,
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    if proc.stdout.readline().strip() != "ready":
        proc.kill()
        raise RuntimeError(f"the worker for {root} did not start")
    return proc


def ask(proc: subprocess.Popen, job: str) -> tuple[float, float]:
    """(wall, CPU) seconds of one run."""
    proc.stdin.write(job + "\n")
    proc.stdin.flush()
    wall, cpu = proc.stdout.readline().split()
    return float(wall), float(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--samples", type=int, default=360_000)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument(
        "--jobs",
        default="kernel,forward,batch",
        help="of kernel, forward, batch, fuse-forward, chunked, fuse-forward-still, chunked-still",
    )
    args = ap.parse_args()
    caches = [
        os.path.join(
            tempfile.gettempdir(), "mrec-ab-numba-" + hashlib.sha1(os.path.abspath(d).encode()).hexdigest()[:12]
        )
        for d in (args.before, args.after)
    ]  # one compile per checkout, kept for the next run
    procs = []
    try:
        for d, c in zip((args.before, args.after), caches):
            procs.append(start(d, args.samples, args.rate, c, args.jobs))
        print(
            f"{args.samples:,} samples at {args.rate:g} Hz, {args.rounds} rounds A B A B ...; "
            f"load average before {' '.join(f'{v:.1f}' for v in os.getloadavg())}"
        )
        print("| job | clock | before best | before median | after best | after median | after/before best | median |")
        print("|---|---|---|---|---|---|---|---|")
        for job in args.jobs.split(","):
            runs: list[list[tuple[float, float]]] = [[], []]
            for _ in range(args.rounds):
                for i, p in enumerate(procs):
                    runs[i].append(ask(p, job))
            for k, clock in enumerate(("wall", "CPU")):
                b, a = ([args.samples / r[k] / 1e6 for r in rs] for rs in runs)
                mb, ma = statistics.median(b), statistics.median(a)
                print(
                    f"| {job} | {clock} | {max(b):.2f} M/s | {mb:.2f} M/s | {max(a):.2f} M/s | {ma:.2f} M/s | "
                    f"{max(a) / max(b):.3f} | {ma / mb:.3f} |",
                    flush=True,
                )
        print(f"load average after {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    finally:
        for p in procs:
            p.stdin.close()
            p.wait(timeout=60)


if __name__ == "__main__":
    main()
