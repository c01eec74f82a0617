"""Attitude accuracy against truth: the simulator's scenarios and the real BROAD trials.

BROAD: tilt (inclination) RMSE in degrees over BROAD's movement mask, NaN reference samples
ignored: BROAD's own metric (broad_utils.calculateRMSE; checked equal for mrec below). Every
filter is run by this script on the same arrays with its published defaults; the earth frame
of each library is detected from the first second at rest (which way its "up" points), not tuned.
Simulator: roll/pitch/heading RMSE and max against the scenario's truth (after the first 10 s);
the stress scenarios of issue 13 (mountain road, hilly road, aircraft climbs) at 5 and 100 Hz,
batch and live, against the goals (roll and pitch RMSE <= 0.5 deg, heading <= 2 deg).
Run: .venv/bin/python benchmarks/accuracy.py [--no-slow] [--only broad|simulator|stress]
(--no-slow skips ahrs' EKF)
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from realdata import REAL_DATA

BROAD = REAL_DATA / "broad"
SCALE = float(os.environ.get("MREC_SIM_SCALE", "1.0"))  # simulator duration_scale
G = 9.80665


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (q[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def up_in_sensor(q: np.ndarray, acc: np.ndarray, rest: slice) -> np.ndarray:
    """The library's estimate of 'up' in sensor axes, whatever its quaternion and earth conventions."""
    m = quat_to_matrix(np.asarray(q, float))
    cands = [m[:, 2, :], -m[:, 2, :], m[:, :, 2], -m[:, :, 2]]  # R^T e_z (q: sensor->earth) or R e_z, up or down
    a = acc[rest] / np.linalg.norm(acc[rest], axis=1, keepdims=True)
    score = [np.nanmean(np.sum(c[rest] * a, axis=1)) for c in cands]
    return cands[int(np.nanargmax(score))]


def tilt_rmse(up_est: np.ndarray, up_ref: np.ndarray, movement: np.ndarray) -> float:
    c = np.clip(np.sum(up_est * up_ref, axis=1) / np.linalg.norm(up_est, axis=1), -1.0, 1.0)
    err = np.degrees(np.arccos(c))[movement]
    return float(np.sqrt(np.nanmean(err**2)))


def broad_trials():
    for f in sorted(BROAD.glob("*.npz")):
        z = np.load(f)
        yield f.stem, {k: z[k] for k in z.files}


def run_broad(slow: bool) -> None:
    sys.path.insert(0, str(BROAD))
    import broad_utils

    from fusion.attitude import FilterParams
    from fusion.estimation import estimate
    from fusion.euler import quat_sensor_to_enu

    names = (
        [
            "mrec smoothed (RTS)",
            "mrec forward (= live)",
            "vqf offline",
            "vqf online",
            "imufusion Ahrs+Bias",
            "ahrs Madgwick",
            "ahrs Mahony",
        ]
        + (["ahrs EKF"] if slow else [])
        + ["gyro integration alone"]
    )
    table: dict[str, dict[str, float]] = {n: {} for n in names}
    for trial, z in broad_trials():
        t, gyr, acc, mag, qref = z["t"], z["gyr"], z["acc"], z["mag"], z["ref_quat"]
        mv = z["movement"].astype(bool)
        fs = 1.0 / (t[1] - t[0])
        rest = slice(0, int(fs))
        m = quat_to_matrix(np.nan_to_num(qref, nan=0.0) + np.where(np.isnan(qref), np.array([1.0, 0, 0, 0]), 0.0))
        up_ref = m[:, 2, :].copy()
        up_ref[np.isnan(qref).any(axis=1)] = np.nan
        for smooth, name in ((True, "mrec smoothed (RTS)"), (False, "mrec forward (= live)")):
            est = estimate(t, gyr, acc, mag, smooth_pass=smooth)
            table[name][trial] = tilt_rmse(est.r, up_ref, mv)
            official = broad_utils.calculateRMSE(quat_sensor_to_enu(est.r, est.psi_rad), qref, mv)[
                "inclination_rmse_deg"
            ]
            assert abs(official - table[name][trial]) < 1e-6, (official, table[name][trial])
        # no accelerometer, no field and no rest (rest_gyro_rps 0 alone no longer stops the rest
        # detector: its thresholds are widened by the sensors' noise, and its drift updates held the
        # tilt within 4-15 deg here)
        alone = FilterParams(acc_gate_g=-1.0, rest_gyro_rps=0.0, rest_min_s=math.inf, use_mag=0.0)
        est = estimate(t, gyr, acc, params=alone, smooth_pass=False)
        table["gyro integration alone"][trial] = tilt_rmse(est.r, up_ref, mv)
        from vqf import VQF, offlineVQF

        g, a, mg = (np.ascontiguousarray(x) for x in (gyr, acc, mag))
        table["vqf offline"][trial] = tilt_rmse(
            up_in_sensor(offlineVQF(g, a, mg, 1 / fs)["quat6D"], acc, rest), up_ref, mv
        )
        table["vqf online"][trial] = tilt_rmse(
            up_in_sensor(VQF(1 / fs).updateBatch(g, a, mg)["quat6D"], acc, rest), up_ref, mv
        )
        table["imufusion Ahrs+Bias"][trial] = tilt_rmse(
            up_in_sensor(run_imufusion(gyr, acc, fs), acc, rest), up_ref, mv
        )
        from ahrs.filters import EKF, Madgwick, Mahony

        table["ahrs Madgwick"][trial] = tilt_rmse(
            up_in_sensor(Madgwick(gyr=gyr, acc=acc, frequency=fs).Q, acc, rest), up_ref, mv
        )
        table["ahrs Mahony"][trial] = tilt_rmse(
            up_in_sensor(Mahony(gyr=gyr, acc=acc, frequency=fs).Q, acc, rest), up_ref, mv
        )
        if slow:
            table["ahrs EKF"][trial] = tilt_rmse(
                up_in_sensor(EKF(gyr=gyr, acc=acc, frequency=fs).Q, acc, rest), up_ref, mv
            )
        print(
            f"  {trial}: " + ", ".join(f"{n.split(' (')[0]} {table[n][trial]:.2f}" for n in names),
            file=sys.stderr,
            flush=True,
        )
    trials = list(next(iter(table.values())).keys())
    print("### BROAD: tilt RMSE (deg), movement phases, 8 trials\n")
    print("| filter | " + " | ".join(t[:2] for t in trials) + " | mean | median |")
    print("|---|" + "---|" * (len(trials) + 2))
    for n in names:
        v = np.array([table[n][t] for t in trials])
        print(f"| {n} | " + " | ".join(f"{x:.2f}" for x in v) + f" | **{v.mean():.3f}** | **{np.median(v):.3f}** |")
    print("\ntrials: " + ", ".join(trials))


def run_imufusion(gyr: np.ndarray, acc: np.ndarray, fs: float) -> np.ndarray:
    import imufusion

    ahrs = imufusion.Ahrs()
    settings = imufusion.AhrsSettings()
    # anchors.md: settings passed to the constructor are ignored in 1.3.x; set each one, then check
    settings.convention = imufusion.CONVENTION_NWU
    settings.gain = 0.5
    settings.acceleration_rejection = 10.0
    settings.magnetic_rejection = 0.0
    settings.rejection_timeout = int(5 * fs)
    settings.sample_rate = int(round(fs))
    ahrs.set_settings(settings)
    bias = imufusion.Bias()
    bs = imufusion.BiasSettings()
    bs.sample_rate = int(round(fs))
    bias.set_settings(bs)
    gd, ag = np.degrees(gyr), acc / G
    q = np.empty((len(gyr), 4))
    for k in range(len(gyr)):
        g = bias.update(gd[k])
        ahrs.update_no_magnetometer(np.asarray(g if g is not None else gd[k], float), ag[k])
        q[k] = ahrs.get_quaternion()
    return q


SIM_SEED = 1
STRESS = ("mountain-road", "hilly-road", "aircraft-climbs")  # issue 13: made to break the method
GOAL_TILT_RMSE_DEG, GOAL_HEADING_RMSE_DEG = 0.5, 2.0


def board_calibration(seed: int = SIM_SEED):
    """The board calibrated the way a user does it: from its own calibration-cube session."""
    from fusion.calibration import calibrate_segments
    from simulator import simulate

    return calibrate_segments(simulate("calibration-cube", seed=seed, duration_scale=SCALE).segments).calibration


def attitude_errors(sim, calibration, smooth: bool = True) -> dict[str, np.ndarray]:
    """fuse_segment's roll/pitch/heading minus the truth (deg), every segment after its first 10 s."""
    from fusion.pipeline import fuse_segment

    errs = {k: [] for k in ("roll", "pitch", "heading")}
    for seg in sim.segments:
        res = fuse_segment(seg, calibration, smooth=smooth)
        truth = _truth_for(sim.truth, seg)
        late = res["t_s"] >= 10.0
        for k in errs:
            d = res[f"{k}_deg"] - truth[f"{k}_deg"]
            if k == "heading":
                d = (d + 180.0) % 360.0 - 180.0
            errs[k].append(d[late])
    return {k: np.concatenate(v) for k, v in errs.items()}


def rmse_and_max(errs: dict[str, np.ndarray]) -> tuple[dict[str, float], dict[str, float]]:
    return (
        {k: float(np.sqrt(np.nanmean(v**2))) for k, v in errs.items()},
        {k: float(np.nanmax(np.abs(v))) for k, v in errs.items()},
    )


def run_simulator() -> None:
    try:
        from simulator import simulate
    except ImportError as e:
        print(f"### Simulator\n\nnot run: simulator.simulate is not importable ({e})\n")
        return

    print("### Simulator: attitude error against truth (deg), after the first 10 s of each segment\n")
    print("| scenario | calibration | samples | roll RMSE | roll max | pitch RMSE | pitch max | heading RMSE |")
    print("|---|---|---|---|---|---|---|---|")
    cal = board_calibration()
    for name in ("storage-box", "car-figure8"):
        t0 = time.perf_counter()
        sim = simulate(name, seed=SIM_SEED, duration_scale=SCALE)
        print(f"  simulated {name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        for label, c in (("board's", cal), ("none (no quadrature compensation)", None)):
            cat = attitude_errors(sim, c)
            rm, mx = rmse_and_max(cat)
            print(
                f"| {name} | {label} | {len(cat['roll'])} | {rm['roll']:.3f} | {mx['roll']:.2f} | {rm['pitch']:.3f} | "
                f"{mx['pitch']:.2f} | {rm['heading']:.2f} |"
            )
    print()


def run_stress(rates=(5.0, 100.0)) -> None:
    """The stress scenarios at the board's 5 Hz and at 100 Hz, batch (dumps) and live (forward)."""
    from simulator import simulate

    print(
        f"### Stress scenarios (issue 13): attitude error against truth (deg), after the first 10 s; "
        f"goals: roll and pitch RMSE <= {GOAL_TILT_RMSE_DEG}, heading RMSE <= {GOAL_HEADING_RMSE_DEG}\n"
    )
    print(
        "| scenario | rate | path | samples | roll RMSE | roll max | pitch RMSE | pitch max | heading RMSE | "
        "heading max | goals |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cal = board_calibration()
    for name in STRESS:
        for rate in rates:
            sim = simulate(name, seed=SIM_SEED, duration_scale=SCALE, rate_hz=rate)
            for smooth, path in ((True, "batch"), (False, "live")):
                cat = attitude_errors(sim, cal, smooth)
                rm, mx = rmse_and_max(cat)
                missed = [
                    k
                    for k, goal in (
                        ("roll", GOAL_TILT_RMSE_DEG),
                        ("pitch", GOAL_TILT_RMSE_DEG),
                        ("heading", GOAL_HEADING_RMSE_DEG),
                    )
                    if not rm[k] <= goal
                ]
                verdict = "met" if not missed else "missed: " + ", ".join(missed)
                print(
                    f"| {name} | {rate:g} Hz | {path} | {len(cat['roll'])} | {rm['roll']:.3f} | {mx['roll']:.2f} | "
                    f"{rm['pitch']:.3f} | {mx['pitch']:.2f} | {rm['heading']:.2f} | {mx['heading']:.2f} | {verdict} |",
                    flush=True,
                )
    print()


def _truth_for(truth, seg) -> dict:
    """Truth angles at each sensor record of the segment (matched by tick)."""
    get = (lambda k: truth[k]) if isinstance(truth, dict) else (lambda k: getattr(truth, k))
    ticks = np.asarray(get("tick"))
    idx = np.searchsorted(ticks, seg.sensors["tick"])
    idx = np.clip(idx, 0, len(ticks) - 1)
    return {k: np.asarray(get(k))[idx] for k in ("roll_deg", "pitch_deg", "heading_deg")}


def machine_line() -> str:
    cpu = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
    model = next(
        (line.split(":", 1)[1].strip() for line in cpu.splitlines() if line.startswith("Model name")),
        platform.processor(),
    )
    load = os.getloadavg()[0]
    return (
        f"machine: {model}, {os.cpu_count()} cores, load {load:.1f}; "
        f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--no-slow", action="store_true", help="skip ahrs' EKF (about 8 k samples/s)")
    ap.add_argument("--only", choices=("broad", "simulator", "stress"))
    args = ap.parse_args()
    print(machine_line() + "\n")
    if args.only in (None, "simulator"):
        run_simulator()
    if args.only in (None, "stress"):
        run_stress()
    if args.only in (None, "broad"):
        run_broad(slow=not args.no_slow)


if __name__ == "__main__":
    main()
