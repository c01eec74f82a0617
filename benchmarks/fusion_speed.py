"""Throughput of the attitude filter and of full fusion (docs/benchmarks/fusion.md).

Data: a synthetic tumbling board (gyro, accelerometer, magnetometer, pressure) as a 4.5 h 5 Hz
recording (81,000 records) and a 1 h 100 Hz one (360,000). Compile time is measured in a fresh
numba cache and reported apart, beside vqf's own first call in a new process (vqf ships compiled
C++, so it has none to pay). vqf and imufusion run on the same arrays.
Run: .venv/bin/python benchmarks/fusion_speed.py [--cpu]
(--cpu: the table by CPU time of this process, for a loaded machine; the compile lines stay wall.)
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="mrec-numba-"))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

G = 9.80665


def recording(n: int, rate_hz: float, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    w = np.stack([0.3 * np.sin(t / 7.0), 0.2 * np.sin(t / 11.0 + 1), 0.1 * np.sin(t / 5.0)], 1)
    w += rng.normal(0, 0.003, w.shape)
    acc = np.tile([0.0, 0.0, G], (n, 1)) + rng.normal(0, 0.05, (n, 3))
    mag = np.tile([18.0, 0.0, -45.0], (n, 1)) + rng.normal(0, 0.3, (n, 3))
    pressure = 101325.0 + rng.normal(0, 5.0, n)
    return t, w, acc, mag, pressure


CLOCK = time.perf_counter  # --cpu: time.process_time, what each run cost this process whatever else ran


def best_of(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        t0 = CLOCK()
        fn()
        best = min(best, CLOCK() - t0)
    return best


_KERNEL_CACHE: dict = {}


def kernel(t, w, acc, mag):
    """forward_compact alone on inputs and outputs allocated (and touched) beforehand."""
    from fusion.attitude import FilterParams, forward_compact, new_state

    n = t.shape[0]
    key = (n, id(t))
    if key not in _KERNEL_CACHE:
        _KERNEL_CACHE.clear()
        y = np.ascontiguousarray(acc / G)
        mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
        gps = np.full(n, np.nan)
        outs = (np.ones((n, 3)), np.ones((n, 3)), np.ones(n), np.ones((n, 6)), np.ones(n), np.ones(n, dtype=np.int64))
        _KERNEL_CACHE[key] = (y, mref, gps, FilterParams().record(), outs)
    y, mref, gps, prm, outs = _KERNEL_CACHE[key]
    forward_compact(t, w, y, mag, gps, np.ones(n), np.full((n, 2), np.nan), mref, prm, *outs, *new_state(), np.nan)


def main() -> None:
    global CLOCK
    if "--cpu" in sys.argv:  # on a loaded machine the wall clock measures the load; vqf runs in this process too
        CLOCK = time.process_time
    from fusion import jit

    t0 = time.perf_counter()
    from fusion.estimation import estimate
    from fusion.pipeline import fuse
    from fusion.samples import Samples

    t, w, acc, mag, p = recording(1000, 100.0)
    estimate(t, w, acc, mag, smooth_pass=True)
    compile_s = time.perf_counter() - t0
    # the same import + first call in a new process on the now-filled cache: what every later run pays
    probe = (
        "import sys, time; t0 = time.perf_counter(); sys.path.insert(0, sys.argv[1]); "
        "sys.path.insert(0, sys.argv[2]); from fusion_speed import recording; "
        "from fusion.estimation import estimate; t, w, a, m, p = recording(1000, 100.0); "
        "estimate(t, w, a, m, smooth_pass=True); print(time.perf_counter() - t0)"
    )
    here = os.path.dirname(os.path.abspath(__file__))
    cached = subprocess.run(
        [sys.executable, "-c", probe, os.path.dirname(here), here],
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ),
    )
    cached_s = float(cached.stdout.strip().splitlines()[-1])
    # what the compared library costs on its first call in a new process (vqf ships compiled C++)
    vqf_probe = (
        "import sys, time; t0 = time.perf_counter(); sys.path.insert(0, sys.argv[1]); "
        "from fusion_speed import recording; from vqf import VQF, offlineVQF; import numpy as np; "
        "t, w, a, m, p = recording(1000, 100.0); g, a, m = (np.ascontiguousarray(x) for x in (w, a, m)); "
        "VQF(0.01).updateBatch(g, a, m); offlineVQF(g, a, m, 0.01); print(time.perf_counter() - t0)"
    )
    vqf_first = subprocess.run([sys.executable, "-c", vqf_probe, here], capture_output=True, text=True)
    vqf_first_s = float(vqf_first.stdout.strip().splitlines()[-1]) if vqf_first.returncode == 0 else float("nan")
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next(
        (line.split(":", 1)[1].strip() for line in cpu.splitlines() if line.startswith("Model name")),
        platform.processor(),
    )
    print(
        f"machine: {model}, {os.cpu_count()} cores, one used; python {platform.python_version()}; numba {jit.NUMBA_ENABLED}"
    )
    print(f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"compile (fresh cache, import + first call): {compile_s:.1f} s")
    print(f"later runs (cache filled, new process, import + first call): {cached_s:.1f} s")
    print(f"vqf, new process, import + first call (online and offline): {vqf_first_s:.2f} s")
    print(f"load average: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")
    print(f"table clock: {'CPU time of this process' if CLOCK is time.process_time else 'wall'} (best of the runs)")
    print()
    print(
        "| data | samples | filter kernel | estimate() forward | estimate() batch (2 passes + RTS) | full fuse() | vqf 6D batch | vqf 9D batch | offlineVQF 9D | imufusion 6D |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for label, n, rate in (("4.5 h at 5 Hz", 81_000, 5.0), ("1 h at 100 Hz", 360_000, 100.0)):
        t, w, acc, mag, p = recording(n, rate)
        s = Samples(t_s=t, gyro_rps=w, acc_mps2=acc, mag_ut=mag, pressure_pa=p)
        kern = best_of(lambda: kernel(t, w, acc, mag), repeat=7)
        fwd = best_of(lambda: estimate(t, w, acc, mag, smooth_pass=False))
        both = best_of(lambda: estimate(t, w, acc, mag, smooth_pass=True))
        full = best_of(lambda: fuse(s, smooth=True), repeat=2)
        cells = [
            f"{n / kern / 1e6:.2f} M/s",
            f"{n / fwd / 1e6:.2f} M/s",
            f"{n / both / 1e6:.2f} M/s",
            f"{full:.2f} s ({n / full / 1e3:.0f} k/s)",
        ]
        try:
            from vqf import VQF, offlineVQF

            ts = 1.0 / rate
            gc, ac, mc = (np.ascontiguousarray(a) for a in (w, acc, mag))
            v6 = best_of(lambda: VQF(ts).updateBatch(gc, ac))
            v9 = best_of(lambda: VQF(ts).updateBatch(gc, ac, mc))
            vo = best_of(lambda: offlineVQF(gc, ac, mc, ts), repeat=1)
            cells += [f"{n / v6 / 1e6:.2f} M/s", f"{n / v9 / 1e6:.2f} M/s", f"{n / vo / 1e6:.2f} M/s"]
        except ImportError:
            cells += ["n/a"] * 3
        try:
            import imufusion

            m = min(n, 100_000)
            gd, ag = np.degrees(w[:m]), acc[:m] / G

            def run_imufusion():
                a = imufusion.Ahrs()
                settings = imufusion.AhrsSettings()
                settings.sample_rate = rate
                a.set_settings(settings)
                for k in range(m):
                    a.update_no_magnetometer(gd[k], ag[k])

            fi = best_of(run_imufusion, repeat=1)
            cells.append(f"{m / fi / 1e6:.2f} M/s")
        except ImportError:
            cells.append("n/a")
        print(f"| {label} | {n:,} | " + " | ".join(cells) + " |")
    print(f"load average after: {' '.join(f'{v:.1f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
