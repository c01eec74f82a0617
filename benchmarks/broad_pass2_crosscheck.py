"""Pass 2's trust in the zero-phase average, held out on BROAD (issue 13.2).

Sample by sample (trials 02, 21, 26 and the rest), the direction of the batch's zero-phase average
alone is offline VQF's tilt to 0.001-0.007 deg RMS: the averages are the same. What differed was
pass 2, the EKF and RTS smoother that take the average as a measurement: with the live filter's
motion floor (`motion_acc_g` 0.01 g, times 2 tau / dt for its correlation) they hold on to the
gyro for tens of seconds in slow motion and at rest, where the average is better; and the
average's norm (1.005 g at rest on trial 26: a scale error the axes share) was read as motion.

This script prints, per trial and by motion class, mrec's batch, the average's direction alone and
offline VQF; then chooses pass 2's motion floor (`smooth_motion_acc_g`) and the rate-dependent part
(`smooth_motion_lever_m`, `fusion.acceleration.lever_residual_g`) on training trials only (lowest
mean tilt RMSE) and reports them held out: 2-fold (A = 02, 07, 21, 26; B = 04, 16, 24, 28, as
benchmarks/broad_heldout.py) and leave-one-out, beside offline VQF (its defaults).

Run: .venv/bin/python benchmarks/broad_pass2_crosscheck.py   (about 10 min on a loaded 2-core machine)
"""

from __future__ import annotations

import itertools
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import broad_trials, machine_line, tilt_rmse, up_in_sensor
from broad_average_crosscheck import held_out_cells, print_leave_one_out
from broad_diagnosis import moving_average, tilt_error_deg
from broad_heldout import folds, reference_up

FLOORS_G = (0.01, 0.0025, 0.001, 0.0003)
LEVERS_M = (0.0, 0.1, 0.2, 0.4)
CLASSES_DPS = (("rest", 0.0, 2.0), ("slow", 2.0, 60.0), ("fast", 60.0, np.inf))


def average_direction(t, gyr, acc, mag, params) -> np.ndarray:
    """The batch's zero-phase average of the force (pass 1's frame), as a unit vector: the tilt
    offline VQF's method would take from it."""
    from fusion.attitude import F_GYRO_BAD, G0, forward_arrays, forward_frame
    from fusion.estimation import centred_average

    n = t.shape[0]
    y = np.ascontiguousarray(acc) / G0
    prm = params.record()
    out = forward_arrays(n)
    mref = np.tile(np.array([np.nan, np.nan, 0.0]), (n, 1))
    forward_frame(
        t, np.ascontiguousarray(gyr), y, np.ascontiguousarray(mag), np.full(n, np.nan), np.ones(n), np.full((n, 2), np.nan), mref, prm,
        out["flags"], out["qgs"], out["st"], out["P"], out["work"],
    )  # fmt: skip
    bad = (out["flags"] & F_GYRO_BAD) != 0
    y2 = centred_average(t, y, out["qgs"], params.smooth_lowpass_s, bad, int(params.smooth_lowpass_order))
    return y2 / np.linalg.norm(y2, axis=1, keepdims=True)


def measure():
    from vqf import offlineVQF

    from fusion.attitude import FilterParams
    from fusion.estimation import estimate

    table: dict[tuple[float, float], dict[str, float]] = {}
    vqf: dict[str, float] = {}
    classes: dict[str, list[str]] = {}
    for trial, z in broad_trials():
        t, g, a, m = z["t"], z["gyr"], z["acc"], z["mag"]
        up_ref, mv = reference_up(z), z["movement"].astype(bool)
        fs = 1.0 / (t[1] - t[0])
        for floor, lever in itertools.product(FLOORS_G, LEVERS_M):
            params = replace(FilterParams(), smooth_motion_acc_g=floor, smooth_motion_lever_m=lever)
            table.setdefault((floor, lever), {})[trial] = tilt_rmse(estimate(t, g, a, m, params=params).r, up_ref, mv)
        gc, ac, mc = (np.ascontiguousarray(x) for x in (g, a, m))
        up_v = up_in_sensor(offlineVQF(gc, ac, mc, 1 / fs)["quat6D"], ac, slice(0, int(fs)))
        vqf[trial] = tilt_rmse(up_v, up_ref, mv)
        # the states side by side, by motion class: the batch as on main before this change
        # (floor 0.01, no lever), the average's direction alone, offline VQF
        old = estimate(t, g, a, m, params=replace(FilterParams(), smooth_motion_acc_g=0.01, smooth_motion_lever_m=0.0))
        up_avg = average_direction(t, g, a, m, FilterParams())
        rate = moving_average(np.degrees(np.linalg.norm(g, axis=1)), int(0.5 * fs))
        errs = [tilt_error_deg(u, up_ref) for u in (old.r, up_avg, up_v)]
        cells = []
        for _, lo, hi in CLASSES_DPS:
            c = mv & (rate >= lo) & (rate < hi) & np.isfinite(errs[2])
            if c.sum() == 0:
                cells.append("-")
                continue
            r = [np.sqrt(np.mean(e[c] ** 2)) for e in errs]
            d = np.sqrt(np.mean(tilt_error_deg(up_avg, up_v)[c] ** 2))
            cells.append(f"{r[0]:.3f} / {r[1]:.3f} / {r[2]:.3f} ({d:.3f}, n {c.sum()})")
        classes[trial] = cells
        print(f"  {trial} done", file=sys.stderr, flush=True)
    return table, vqf, classes


def main() -> None:
    print(machine_line() + "\n")
    table, vqf, classes = measure()
    names = sorted(vqf)
    short = {n: n[:2] for n in names}
    print("### The states by motion class: batch before / the average's direction alone / offline VQF\n")
    print("(tilt RMSE, deg, over the movement mask; in brackets the average's direction against VQF's tilt)\n")
    print("| trial | " + " | ".join(c[0] for c in CLASSES_DPS) + " |")
    print("|---|" + "---|" * len(CLASSES_DPS))
    for n in names:
        print(f"| {short[n]} | " + " | ".join(classes[n]) + " |")
    print("\n### Every setting on every trial (tilt RMSE, deg; for reference, not held out)\n")
    print("| floor g | lever m | " + " | ".join(short[n] for n in names) + " | mean | median |")
    print("|---|---|" + "---|" * (len(names) + 2))
    for (floor, lever), v in sorted(table.items(), key=lambda kv: (-kv[0][0], kv[0][1])):
        x = np.array([v[n] for n in names])
        cells = " | ".join(f"{e:.4f}" for e in x)
        print(f"| {floor:g} | {lever:g} | {cells} | {x.mean():.4f} | {np.median(x):.4f} |")
    x = np.array([vqf[n] for n in names])
    print("| vqf offline | | " + " | ".join(f"{e:.4f}" for e in x) + f" | {x.mean():.4f} | {np.median(x):.4f} |")

    print("\n### Held out: floor and lever chosen on the training trials only (mean / median, deg)\n")
    print("| fold | held out | mrec batch, chosen | before (0.01 g, no lever) | vqf offline | chosen |")
    print("|---|---|---|---|---|---|")
    keys = list(table)
    loo: dict[str, dict[str, float]] = {"mrec batch, chosen": {}, "before": {}}
    for fold, train, test in folds(names):
        pick = min(keys, key=lambda k: np.mean([table[k][t] for t in train]))
        cols = {"mrec batch, chosen": [table[pick][t] for t in test], "before": [table[(0.01, 0.0)][t] for t in test]}
        cells = held_out_cells(cols, [vqf[t] for t in test], loo, test, digits=4)
        chosen = f"floor {pick[0]:g} g, lever {pick[1]:g} m"
        print(f"| {fold} | {', '.join(short[t] for t in test)} | " + " | ".join(cells) + f" | {chosen} |")
    print_leave_one_out(loo, vqf, names, digits=4)


if __name__ == "__main__":
    main()
