"""The batch path's averaging filter held out on BROAD (issue 13.2): first order against VQF's
second-order Butterworth, its time constant chosen on the training trials only.

benchmarks/broad_diagnosis.py found the batch behind offline VQF in slow motion, and a shorter
first-order average closing half of that gap while losing more in fast motion. Offline VQF averages
the force with a zero-phase second-order Butterworth (pass band further out, stop band twice as
steep); `FilterParams.smooth_lowpass_order` = 2 gives the batch path the same shape. For each
order, the time constant `smooth_lowpass_s` is chosen among 1.5, 3 and 6 s on the training trials
(lowest mean tilt RMSE) and reported on the held-out ones: 2-fold (A = 02, 07, 21, 26; B = 04, 16,
24, 28, as benchmarks/broad_heldout.py) and leave-one-out, beside offline VQF (its defaults) on the
same trials. The order itself is also chosen per fold ("order chosen").

Run: .venv/bin/python benchmarks/broad_average_crosscheck.py   (a few minutes once compiled)
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import broad_trials, machine_line, tilt_rmse, up_in_sensor
from broad_heldout import folds, reference_up, up_from_fused

TAUS_S = (1.5, 3.0, 6.0)
ORDERS = (1, 2)


def measure() -> tuple[dict, dict, list[str]]:
    from vqf import offlineVQF

    from fusion.attitude import FilterParams
    from fusion.pipeline import fuse
    from fusion.samples import Samples

    table: dict[tuple[int, float], dict[str, float]] = {}
    vqf: dict[str, float] = {}
    names = []
    for trial, z in broad_trials():
        names.append(trial)
        samples = Samples(t_s=z["t"], gyro_rps=z["gyr"], acc_mps2=z["acc"], mag_ut=z["mag"])
        up_ref, mv = reference_up(z), z["movement"].astype(bool)
        for order in ORDERS:
            for tau in TAUS_S:
                params = replace(FilterParams(), smooth_lowpass_s=tau, smooth_lowpass_order=float(order))
                up = up_from_fused(fuse(samples, smooth=True, params=params))
                table.setdefault((order, tau), {})[trial] = tilt_rmse(up, up_ref, mv)
        fs = 1.0 / (z["t"][1] - z["t"][0])
        g, a, m = (np.ascontiguousarray(x) for x in (z["gyr"], z["acc"], z["mag"]))
        vqf[trial] = tilt_rmse(up_in_sensor(offlineVQF(g, a, m, 1 / fs)["quat6D"], a, slice(0, int(fs))), up_ref, mv)
        print(f"  {trial} done", file=sys.stderr, flush=True)
    return table, vqf, sorted(names)


def choose(table: dict, keys: list, training: list[str]):
    return min(keys, key=lambda k: np.mean([table[k][t] for t in training]))


def held_out_cells(cols: dict, ref: list, loo: dict, test: list[str], digits: int) -> list[str]:
    """One fold's table cells (each column's held-out figure, then offline VQF's); a fold that holds
    out one trial also fills that trial's leave-one-out entry."""
    if len(test) == 1:
        for k in loo:
            loo[k][test[0]] = cols[k][0]
        return [f"{cols[k][0]:.{digits}f}" for k in loo] + [f"{ref[0]:.{digits}f}"]
    cells = [f"{np.mean(cols[k]):.4f} / {np.median(cols[k]):.4f}" for k in loo]
    return cells + [f"{np.mean(ref):.4f} / {np.median(ref):.4f}"]


def print_leave_one_out(loo: dict, vqf: dict, names: list[str], digits: int) -> None:
    """The leave-one-out table: each row's held-out figure per trial, then offline VQF's."""
    print("\n### Leave-one-out over the 8 trials\n")
    print("| batch | " + " | ".join(n[:2] for n in names) + " | mean | median |")
    print("|---|" + "---|" * (len(names) + 2))
    for k, v in list(loo.items()) + [("vqf offline", vqf)]:
        x = np.array([v[n] for n in names])
        cells = " | ".join(f"{e:.{digits}f}" for e in x)
        print(f"| {k} | {cells} | **{x.mean():.4f}** | **{np.median(x):.4f}** |")


def main() -> None:
    print(machine_line() + "\n")
    table, vqf, names = measure()
    short = {n: n[:2] for n in names}
    print("### Every setting on every trial (tilt RMSE, deg; for reference, not held out)\n")
    print("| order | tau s | " + " | ".join(short[n] for n in names) + " | mean | median |")
    print("|---|---|" + "---|" * (len(names) + 2))
    for (order, tau), v in sorted(table.items()):
        x = np.array([v[n] for n in names])
        print(
            f"| {order} | {tau:g} | " + " | ".join(f"{e:.3f}" for e in x) + f" | {x.mean():.4f} | {np.median(x):.4f} |"
        )
    x = np.array([vqf[n] for n in names])
    print("| vqf offline | 3 | " + " | ".join(f"{e:.3f}" for e in x) + f" | {x.mean():.4f} | {np.median(x):.4f} |")

    print("\n### Held out: tau (and the order) chosen on the training trials only (mean / median, deg)\n")
    print(
        "| fold | held out | first order, tau chosen | second order, tau chosen | order chosen | vqf offline | chosen |"
    )
    print("|---|---|---|---|---|---|---|")
    loo: dict[str, dict[str, float]] = {"first order": {}, "second order": {}, "order chosen": {}}
    for fold, train, test in folds(names):
        picks = {
            "first order": choose(table, [(1, t) for t in TAUS_S], train),
            "second order": choose(table, [(2, t) for t in TAUS_S], train),
            "order chosen": choose(table, list(table), train),
        }
        cols = {k: [table[p][t] for t in test] for k, p in picks.items()}
        cells = held_out_cells(cols, [vqf[t] for t in test], loo, test, digits=3)
        chosen = "; ".join(f"{k}: order {p[0]}, tau {p[1]:g} s" for k, p in picks.items())
        print(f"| {fold} | {', '.join(short[t] for t in test)} | " + " | ".join(cells) + f" | {chosen} |")
    print_leave_one_out(loo, vqf, names, digits=3)


if __name__ == "__main__":
    main()
