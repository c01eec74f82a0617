"""The gyro's noise density on the forward (live, `--forward-only`) path: as given, the whole file's, learnt causally.

A CSV does not say how noisy its gyro is. The stress scenarios (simulator, seed 1, 5 and 100 Hz,
the board's calibration: a CSV's samples) through the forward engine (`fusion.chunked.ChunkedFusion`,
what `mrec fuse --csv --forward-only` and a live session run) with the figure as given
(`FilterParams(gyro_noise_from_rest=False)`), with the whole file's
`fusion.stillness.gyro_noise_density_at_rest` (an upper bound on what a causal estimate can give:
it reads the future) and with `FilterParams()`, which learns it causally (`fusion.stillness.RestNoise`).
Roll, pitch (RMSE / max) and heading RMSE in deg after the first 10 s. Then BROAD's 8 trials'
forward tilt RMSE (`fusion.pipeline.forward_estimate_learning`, the learning forward filter) and
the densities each way reads.

Run: .venv/bin/python benchmarks/live_gyro_noise.py [--no-causal] [--only stress|broad]
(about 10 min on a loaded 2-core machine)
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import (
    BROAD,
    SIM_SEED,
    _truth_for,
    board_calibration,
    broad_trials,
    machine_line,
    quat_to_matrix,
    tilt_rmse,
)

STRESS = ("mountain-road", "hilly-road", "aircraft-climbs")


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.nanmean(x**2)))


def errors(out: dict, truth: dict) -> str:
    late = out["t_s"] >= 10.0
    dr = (out["roll_deg"] - truth["roll_deg"])[late]
    dp = (out["pitch_deg"] - truth["pitch_deg"])[late]
    dh = ((out["heading_deg"] - truth["heading_deg"] + 180.0) % 360.0 - 180.0)[late]
    return f"{rms(dr):.3f}, {rms(dp):.3f} / {np.nanmax(np.abs(dp)):.2f}, {rms(dh):.2f}"


def run_stress(causal: bool) -> None:
    from fusion.attitude import FilterParams
    from fusion.chunked import ChunkedFusion
    from fusion.conversion import samples_from_segment
    from fusion.stillness import gyro_noise_density_at_rest
    from simulator import simulate

    print(machine_line() + "\n")
    head = ["as given (0.015)", "whole file's at rest (upper bound)"] + (
        ["learnt causally (FilterParams())"] if causal else []
    )
    print("| scenario | rate | " + " | ".join(head) + " | density: whole file / causal at the end (deg/s/sqrt(Hz)) |")
    print("|---|---|" + "---|" * (len(head) + 1))
    cal = board_calibration()
    given = FilterParams(gyro_noise_from_rest=False)
    for name in STRESS:
        for rate in (5.0, 100.0):
            sim = simulate(name, seed=SIM_SEED, rate_hz=rate)
            for seg in sim.segments:
                s = samples_from_segment(seg, cal)
                truth = _truth_for(sim.truth, seg)
                whole = gyro_noise_density_at_rest(s.t_s, s.gyro_rps, s.acc_mps2)
                upper = replace(given, gyro_noise_density=max(given.gyro_noise_density, whole))
                cells = [errors(ChunkedFusion(given).push(s), truth), errors(ChunkedFusion(upper).push(s), truth)]
                learnt = math.nan
                if causal:
                    fusion = ChunkedFusion(FilterParams())
                    cells.append(errors(fusion.push(s), truth))
                    learnt = fusion.gyro_noise_density
                print(
                    f"| {name} | {rate:g} Hz | "
                    + " | ".join(cells)
                    + f" | {math.degrees(whole):.4f} / {math.degrees(learnt):.4f} |",
                    flush=True,
                )


def run_broad(causal: bool) -> None:
    from fusion.attitude import FilterParams
    from fusion.estimation import estimate
    from fusion.stillness import gyro_noise_density_at_rest

    print(f"\n{machine_line()}\n")
    rows: dict[str, list[float]] = {"as given": [], "learnt causally": []}
    dens: list[str] = []
    for trial, z in broad_trials():
        t, gyr, acc, mag, qref = z["t"], z["gyr"], z["acc"], z["mag"], z["ref_quat"]
        mv = z["movement"].astype(bool)
        m = quat_to_matrix(np.nan_to_num(qref, nan=0.0) + np.where(np.isnan(qref), np.array([1.0, 0, 0, 0]), 0.0))
        up_ref = m[:, 2, :].copy()
        up_ref[np.isnan(qref).any(axis=1)] = np.nan
        est = estimate(t, gyr, acc, mag, smooth_pass=False)
        rows["as given"].append(tilt_rmse(est.r, up_ref, mv))
        whole = gyro_noise_density_at_rest(t, gyr, acc)
        learnt = math.nan
        if causal:
            from fusion.pipeline import forward_estimate_learning

            est2, learnt = forward_estimate_learning(t, gyr, acc, mag, None, None, FilterParams(), None)
            rows["learnt causally"].append(tilt_rmse(est2.r, up_ref, mv))
        dens.append(f"{trial[:2]}: {math.degrees(whole):.4f} / {math.degrees(learnt):.4f}")
    trials = [t[:2] for t, _ in broad_trials()]
    print("| BROAD forward | " + " | ".join(trials) + " | mean | median |")
    print("|---|" + "---|" * (len(trials) + 2))
    for k, v in rows.items():
        if v:
            a = np.array(v)
            print(f"| {k} | " + " | ".join(f"{x:.3f}" for x in a) + f" | **{a.mean():.4f}** | **{np.median(a):.4f}** |")
    print("\ndensity at rest, whole file / causal used at the end (deg/s/sqrt(Hz)): " + "; ".join(dens))
    print(f"(BROAD at {BROAD})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-causal", action="store_true", help="only the figure as given and the whole file's")
    ap.add_argument("--only", choices=("stress", "broad"))
    args = ap.parse_args()
    if args.only != "broad":
        run_stress(not args.no_causal)
    if args.only != "stress":
        run_broad(not args.no_causal)


if __name__ == "__main__":
    main()
