"""Where the filter kernel's time goes: its CPU time with one stage of `_step` switched off at a time.

The stages are inlined into `_step`, so a sampling profiler sees one function. Instead this copies
fusion/ into a scratch directory, puts a run-time switch (a `prof_skip` parameter in the params
record) in front of each stage, compiles once, and times `forward_compact` on the recording of
benchmarks/fusion_speed.py with each stage off in turn, variant after variant in every round (the
load is shared). A stage switched off also changes what the later stages see (no correction: no
gate passes the same way), so the savings are the stage's cost to within that, and need not add up.
The code under test is never changed: a source line this expects and does not find is an error.

Run: .venv/bin/python benchmarks/kernel_stages.py [--rounds 9] [--samples 360000]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# (variant number, what it switches off, [(source line(s), the same behind the switch)])
SWITCHES = [
    (
        1,
        "time update (predict: eqs. 5-6, 9-12)",
        [
            (
                "    flags = _time_update(s, P, w, dt, gyro_bad, p, wk)  # eqs. (5)-(6), (9)-(12)\n",
                "    flags = 0\n    if p.prof_skip != 1.0:\n"
                "        flags = _time_update(s, P, w, dt, gyro_bad, p, wk)  # eqs. (5)-(6), (9)-(12)\n",
            )
        ],
    ),
    (
        2,
        "low-pass coefficients + rest detection",
        [
            (
                "    _lowpass_coefficients(s.lp, s.lp_alt, dt, p)\n    rest = _at_rest(s, w, y, dt, gyro_bad, p)\n",
                "    rest = False\n    if p.prof_skip != 2.0:\n        _lowpass_coefficients(s.lp, s.lp_alt, dt, p)\n"
                "        rest = _at_rest(s, w, y, dt, gyro_bad, p)\n",
            )
        ],
    ),
    (
        3,
        "GPS fix + standing still",
        [
            (
                "    _gps_fix(s, gps_speed)\n    still = _standing_still(s, P, y, rest, dt, p)\n",
                "    still = False\n    if p.prof_skip != 3.0:\n        _gps_fix(s, gps_speed)\n"
                "        still = _standing_still(s, P, y, rest, dt, p)\n",
            )
        ],
    ),
    (
        4,
        "inertial average + accelerometer update",
        [
            (
                "    if y0 == y0 and y1 == y1 and y2 == y2:\n",
                "    if p.prof_skip != 4.0 and y0 == y0 and y1 == y1 and y2 == y2:\n",
            )
        ],
    ),
    (
        5,
        "GPS velocity difference",
        [("    if _velocity_difference(", "    if p.prof_skip != 5.0 and _velocity_difference(")],
    ),
    (
        6,
        "north orthogonalisation + heading update",
        [
            (
                "    _north_orthogonal(s.n, s.x[0:3])\n    flags |= _heading_update(s, P, mag, mref, dt, p, wk)\n",
                "    if p.prof_skip != 6.0:\n        _north_orthogonal(s.n, s.x[0:3])\n"
                "        flags |= _heading_update(s, P, mag, mref, dt, p, wk)\n",
            )
        ],
    ),
    (
        7,
        "the whole step (what is left: the loop and its outputs)",
        [
            (
                "        flags[k] = _step(s, P, gyro[k], y[k], mag[k], gps_speed[k], ground[k], course[k, 0], course[k, 1], mref[k], dt, p, wk)\n"
                "        for i in range(3):\n            rs[k, i] = x[i]\n",
                "        if p.prof_skip != 7.0:\n"
                "            flags[k] = _step(s, P, gyro[k], y[k], mag[k], gps_speed[k], ground[k], course[k, 0], course[k, 1], mref[k], dt, p, wk)\n"
                "        for i in range(3):\n            rs[k, i] = x[i]\n",
            )
        ],
    ),
    (
        8,
        "accelerometer update: _update_tilt (with its rebase_tangent)",
        [
            (
                "    _update_tilt(s, P, nu0, nu1, nu2, rvar, k)\n    return True\n",
                "    if p.prof_skip == 8.0:\n        return True\n    _update_tilt(s, P, nu0, nu1, nu2, rvar, k)\n"
                "    return True\n",
            )
        ],
    ),
    (
        10,
        "time update: the covariance's Phi P Phi^T",
        [
            (
                "    _tangent_transition(e, P, jr, dt, wk)  # P <- Phi P Phi^T\n",
                "    if p.prof_skip != 10.0:\n        _tangent_transition(e, P, jr, dt, wk)  # P <- Phi P Phi^T\n",
            )
        ],
    ),
    (
        11,
        "heading update: _north_update (the field check kept)",
        [
            (
                "    if _north_update(s, P, mag, sin_dip, mref, p, wk):\n",
                "    if p.prof_skip != 11.0 and _north_update(s, P, mag, sin_dip, mref, p, wk):\n",
            )
        ],
    ),
]

PARAM_LINE = "    gps_speed_noise_mps: float = 0.1"

WORKER = r"""
import statistics, sys, time
root, n, rate, rounds = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
variants = [int(v) for v in sys.argv[5].split(",")]
sys.path[:0] = [root, root + "/benchmarks"]
import numpy as np
import fusion_speed
from fusion.attitude import FilterParams, forward_compact, new_state
t, w, acc, mag, _ = fusion_speed.recording(n, rate)
y = np.ascontiguousarray(acc / fusion_speed.G)
mref = np.tile([np.nan, np.nan, 0.0], (n, 1))
gps = np.full(n, np.nan)
ground = np.ones(n)
outs = (np.ones((n, 3)), np.ones((n, 3)), np.ones(n), np.ones((n, 6)), np.ones(n), np.ones(n, dtype=np.int64))
recs = {v: FilterParams(prof_skip=float(v)).record() for v in variants}
def run(v):
    forward_compact(t, w, y, mag, gps, ground, np.full((n, 2), np.nan), mref, recs[v], *outs, *new_state(), np.nan)
c0 = time.process_time()
run(0)
print("compile", time.process_time() - c0, flush=True)
for r in range(rounds):
    for v in variants:
        c0 = time.process_time()
        run(v)
        print(v, time.process_time() - c0, flush=True)
"""


PROF_SKIP_LINE = "    prof_skip: float = 0.0  # benchmarks/kernel_stages.py, smoother_stages.py only\n"


def patched_copy(dest: Path, patches: dict[str, list[tuple[str, str]]]) -> None:
    """fusion/ and benchmarks/fusion_speed.py copied to dest, each fusion file's edits put in (old, new:
    each old text must be there once, or the code under test changed and the switch would be lost)."""
    shutil.copytree(ROOT / "fusion", dest / "fusion", ignore=shutil.ignore_patterns("__pycache__"))
    (dest / "benchmarks").mkdir()
    shutil.copy(ROOT / "benchmarks" / "fusion_speed.py", dest / "benchmarks")
    for name, edits in patches.items():
        path = dest / "fusion" / name
        src = path.read_text()
        for old, new in edits:
            if src.count(old) != 1:
                raise SystemExit(f"fusion/{name} changed: this benchmark expects once: {old!r}")
            src = src.replace(old, new)
        path.write_text(src)


def timed_variants(worker: str, names: dict[int, str], patches, args, prefix: str) -> None:
    """Run worker (argv: scratch root, samples, rate, rounds, variants; prints "variant seconds" per
    run) in a patched copy with its own numba cache, and print each variant's CPU time and saving."""
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        patched_copy(Path(tmp), patches)
        env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        load0 = os.getloadavg()
        argv = [tmp, str(args.samples), str(args.rate), str(args.rounds), ",".join(map(str, names))]
        out = subprocess.run(
            [sys.executable, "-c", worker, *argv], env=env, check=True, capture_output=True, text=True
        ).stdout
    cpu: dict[int, list[float]] = {v: [] for v in names}
    for line in out.splitlines():
        key, value = line.split()
        if key != "compile":
            cpu[int(key)].append(float(value))
    load1 = os.getloadavg()
    full = statistics.median(cpu[0])
    print(
        f"{args.samples:,} samples at {args.rate:g} Hz, {args.rounds} rounds, CPU time (time.process_time); "
        f"load average {load0[0]:.1f} -> {load1[0]:.1f}"
    )
    print("| switched off | median | best | ns/sample | saves (median) |")
    print("|---|---|---|---|---|")
    for v, name in names.items():
        m = statistics.median(cpu[v])
        print(
            f"| {name} | {m * 1e3:.1f} ms | {min(cpu[v]) * 1e3:.1f} ms | {m / args.samples * 1e9:.0f} | "
            f"{100 * (full - m) / full:.1f} % |"
        )


def stage_args(doc: str) -> argparse.Namespace:
    """--rounds, --samples, --rate of a stage benchmark (doc: its docstring)."""
    ap = argparse.ArgumentParser(description=doc.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--samples", type=int, default=360_000)
    ap.add_argument("--rate", type=float, default=100.0)
    return ap.parse_args()


def main() -> None:
    args = stage_args(__doc__)
    names = {0: "nothing (the full step)"} | {v: name for v, name, _ in SWITCHES}
    edits = [(PARAM_LINE, PROF_SKIP_LINE + PARAM_LINE)] + [edit for _, _, patch in SWITCHES for edit in patch]
    timed_variants(WORKER, names, {"attitude.py": edits}, args, "mrec-stages-")


if __name__ == "__main__":
    main()
