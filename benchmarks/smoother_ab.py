"""Before/after speed and numbers of the RTS smoother alone, interleaved in one process (issue 13.3).

The smoother of another commit (`git show REF:fusion/smoother.py`, loaded as its own module and
compiled beside today's) and today's `fusion.smoother.smooth` run on the same pass-2 states of the
synthetic recording of benchmarks/fusion_speed.py (1 h at 100 Hz), in turns A B A B; each run gets
fresh copies of the states (copied outside the timing). Prints the best and median wall and CPU
(time.process_time) time of each and the largest difference of every output.
REF must store pass 2 as `forward` has since branch B10 (21 numbers of P a sample, the filtered
heading); an older smoother read the full P and north. A REF whose smoother reads the 6x6
embedding of P (before S12's tangent smoother: no `_unpack_stored`) is given that embedding, made
from what today's `forward` stores (tests/fusion/smoother6_reference.py's `embed_stored`), outside
the timing.

Run: .venv/bin/python benchmarks/smoother_ab.py [--before REF] [--rounds N] [--samples N]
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
from smoother6_reference import embed_stored  # noqa: E402

from fusion import smoother  # noqa: E402
from fusion.attitude import FORWARD_STORED, G0, FilterParams, forward, forward_arrays, new_state  # noqa: E402
from fusion.estimation import held_gyro  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--before", default="main", help="git ref of the smoother to compare with (default main)")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--samples", type=int, default=360_000)
    args = ap.parse_args()
    n, rate = args.samples, 100.0
    t, w, acc, mag, _ = fusion_speed.recording(n, rate)
    y = np.ascontiguousarray(acc / G0)
    prm = FilterParams().record()
    out = forward_arrays(n)
    forward(
        t,
        w,
        y,
        mag,
        np.full(n, np.nan),
        np.ones(n),
        np.full((n, 2), np.nan),
        np.tile([np.nan, np.nan, 0.0], (n, 1)),
        prm,
        *(out[k] for k in FORWARD_STORED),
        *new_state(),
    )
    gyro = held_gyro(w)
    before = module_at(args.before, "fusion/smoother.py", "smoother_before")

    heading = tuple(out[k] for k in ("psi_filt", "phs", "psi_pred", "ph_pred"))  # read only
    ps_of = {smoother: out["ps"], before: out["ps"] if hasattr(before, "_unpack_stored") else embed_stored(out["ps"])}

    def run(mod):
        priors = (ps_of[mod], *heading)
        xs = out["xs"].copy()
        psi, ph = np.zeros(n), np.zeros(n)
        r, drift, p_rr = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3))
        c0, t0 = time.process_time(), time.perf_counter()
        mod.smooth(t, gyro, prm, xs, *priors, psi, ph, out["flags"], mod.new_work(), r, drift, p_rr)
        return (time.perf_counter() - t0, time.process_time() - c0), (xs, p_rr, psi, ph)

    _, a_out = run(before)  # compiles both
    _, b_out = run(smoother)
    diffs = [float(np.nanmax(np.abs(a - b))) for a, b in zip(a_out, b_out)]
    same_nan = all(np.array_equal(np.isnan(a), np.isnan(b)) for a, b in zip(a_out, b_out))
    print(
        f"# {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, load average "
        f"{os.getloadavg()[0]:.1f}; {n:,} samples at {rate:g} Hz, {args.rounds} rounds interleaved, "
        f"before = {args.before}"
    )
    print(
        "largest difference (x, P of r, heading, heading variance): "
        + ", ".join(f"{d:.1e}" for d in diffs)
        + f"; NaN pattern {'the same' if same_nan else 'DIFFERENT'}"
    )
    ra, rb = [], []
    for _ in range(args.rounds):
        ra.append(run(before)[0])
        rb.append(run(smoother)[0])
    print("| clock | before best | before median | after best | after median | before/after median |")
    print("|---|---:|---:|---:|---:|---:|")
    for k, clock in enumerate(("wall", "CPU")):
        ma, mb = statistics.median(x[k] for x in ra), statistics.median(x[k] for x in rb)
        print(
            f"| {clock} | {min(x[k] for x in ra) * 1e3:.0f} ms | {ma * 1e3:.0f} ms | "
            f"{min(x[k] for x in rb) * 1e3:.0f} ms | {mb * 1e3:.0f} ms | {ma / mb:.2f}x |",
            flush=True,
        )
    print(f"# load average after {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
