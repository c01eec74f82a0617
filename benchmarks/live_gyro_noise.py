"""The gyro's noise density on the forward (live, `--forward-only`) path: as given, the whole file's, learnt causally.

A CSV does not say how noisy its gyro is. The stress scenarios (simulator, seed 1, 5 and 100 Hz,
the board's calibration: a CSV's samples) through the forward engine (`fusion.chunked.ChunkedFusion`,
what `mrec fuse --csv --forward-only` and a live session run) with the figure as given
(`FilterParams(gyro_noise_from_rest=False)`), with the whole file's
`fusion.stillness.gyro_noise_density_at_rest` (an upper bound on what a causal estimate can give:
it reads the future), with `FilterParams()`, which learns it causally (`fusion.stillness.RestNoise`),
and with the board's own figures (`FilterParams.for_board`, what its live session runs).
Roll, pitch (RMSE / max) and heading RMSE in deg after the first 10 s; then the same recordings
begun on the move (from the first fix over 5 m/s: the first rest to learn from is the first stop). Then BROAD's 8 trials'
forward tilt RMSE (`fusion.estimation.forward_estimate_learning`, the learning forward filter) and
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
    late = out["t_s"] - out["t_s"][0] >= 10.0
    dr = (out["roll_deg"] - truth["roll_deg"])[late]
    dp = (out["pitch_deg"] - truth["pitch_deg"])[late]
    dh = ((out["heading_deg"] - truth["heading_deg"] + 180.0) % 360.0 - 180.0)[late]
    return f"{rms(dr):.3f}, {rms(dp):.3f} / {np.nanmax(np.abs(dp)):.2f}, {rms(dh):.2f}"


def on_the_move(s, truth: dict, speed_mps: float = 5.0):
    """The samples and truth from the first fix faster than speed_mps on: a recording begun while
    driving (or flying), so the first rest to learn from is the first stop."""
    fast = np.flatnonzero(np.nan_to_num(s.gps_speed_mps, nan=0.0) > speed_mps)
    k = int(fast[0]) if fast.size else 0
    cut = {f: (None if getattr(s, f) is None else getattr(s, f)[k:]) for f in s.__dataclass_fields__}
    return type(s)(**cut), {key: v[k:] for key, v in truth.items()}


def run_stress(causal: bool, moving_start: bool = False) -> None:
    from fusion.attitude import FilterParams
    from fusion.chunked import ChunkedFusion
    from fusion.conversion import samples_from_segment
    from fusion.stillness import gyro_noise_density_at_rest
    from simulator import simulate

    print(machine_line() + ("; the recordings begun on the move (over 5 m/s)" if moving_start else "") + "\n")
    head = (
        ["as given (0.015)", "whole file's at rest (upper bound)"]
        + (["learnt causally (FilterParams())"] if causal else [])
        + ["FilterParams.for_board (the board's live)"]
    )
    print(
        "| scenario | rate | "
        + " | ".join(head)
        + " | density: whole file / causal at the end (deg/s/sqrt(Hz)), raised after |"
    )
    print("|---|---|" + "---|" * (len(head) + 1))
    cal = board_calibration()
    given = FilterParams(gyro_noise_from_rest=False)
    for name in STRESS:
        for rate in (5.0, 100.0):
            sim = simulate(name, seed=SIM_SEED, rate_hz=rate)
            for seg in sim.segments:
                s = samples_from_segment(seg, cal)
                truth = _truth_for(sim.truth, seg)
                if moving_start:
                    s, truth = on_the_move(s, truth)
                whole = gyro_noise_density_at_rest(s.t_s, s.gyro_rps, s.acc_mps2)
                upper = replace(given, gyro_noise_density=max(given.gyro_noise_density, whole))
                cells = [errors(ChunkedFusion(given).push(s), truth), errors(ChunkedFusion(upper).push(s), truth)]
                learnt, raised = math.nan, None
                if causal:
                    fusion = ChunkedFusion(FilterParams())
                    cells.append(errors(fusion.push(s), truth))
                    learnt, raised = fusion.gyro_noise_density, fusion.gyro_noise_raised_at_s
                cells.append(errors(ChunkedFusion(FilterParams.for_board(rate)).push(s), truth))
                print(
                    f"| {name} | {rate:g} Hz | "
                    + " | ".join(cells)
                    + f" | {math.degrees(whole):.4f} / {math.degrees(learnt):.4f}, "
                    + ("never" if raised is None else f"{raised:.0f} s of {s.t_s[-1] - s.t_s[0]:.0f}")
                    + " |",
                    flush=True,
                )


def run_broad(causal: bool) -> None:
    from fusion.attitude import FilterParams
    from fusion.estimation import estimate
    from fusion.stillness import gyro_noise_density_at_rest

    print(f"\n{machine_line()}\n")
    rows: dict[str, list[float]] = {"as given": [], "learnt causally": []}
    dens: list[str] = []
    same: list[bool] = []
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
            from fusion.estimation import forward_estimate_learning

            est2, learnt = forward_estimate_learning(t, gyr, acc, mag, None, None, FilterParams(), None)
            rows["learnt causally"].append(tilt_rmse(est2.r, up_ref, mv))
            same.append(bool(np.array_equal(est.r, est2.r, equal_nan=True)))
        dens.append(f"{trial[:2]}: {math.degrees(whole):.4f} / {math.degrees(learnt):.4f}")
    trials = [t[:2] for t, _ in broad_trials()]
    print("| BROAD forward | " + " | ".join(trials) + " | mean | median |")
    print("|---|" + "---|" * (len(trials) + 2))
    for k, v in rows.items():
        if v:
            a = np.array(v)
            print(f"| {k} | " + " | ".join(f"{x:.3f}" for x in a) + f" | **{a.mean():.4f}** | **{np.median(a):.4f}** |")
    print("\ndensity at rest, whole file / causal used at the end (deg/s/sqrt(Hz)): " + "; ".join(dens))
    print(f"learnt = as given, bit for bit, on {sum(same)} of {len(same)} trials (BROAD at {BROAD})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-causal", action="store_true", help="only the figure as given and the whole file's")
    ap.add_argument("--only", choices=("stress", "broad"))
    args = ap.parse_args()
    if args.only != "broad":
        run_stress(not args.no_causal)
        run_stress(not args.no_causal, moving_start=True)
    if args.only != "stress":
        run_broad(not args.no_causal)


if __name__ == "__main__":
    main()
