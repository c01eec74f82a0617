"""Where in time the batch path's BROAD tilt error is, beside offline VQF's (issue 13.2).

For each of the 8 real BROAD trials, the tilt error of mrec's batch path (`fuse(smooth=True)`) and
of offline VQF (its published defaults) is split by what the IMU was doing at that sample:
- rest: the gyro's norm, averaged over 0.5 s, under 2 deg/s (VQF's own rest threshold);
- slow motion: that average under 60 deg/s;
- fast motion: above it;
and by whether the accelerometer's norm is within 2 % of g (the force is gravity) or not (the
hand's own acceleration). Each cell: tilt RMSE of mrec and of VQF over those samples of BROAD's
movement mask, and the share of the trial's squared error they hold. Then the gyro bias both
filters estimate (mean over the movement, and the RMS difference between them) against the reference's (the gyro's reading
minus the rate of the optical reference, averaged where the IMU turns slower than 10 deg/s), because an error
in the bias becomes a tilt error during motion, where the accelerometer is down-weighted.

Run: .venv/bin/python benchmarks/broad_diagnosis.py   (about 2 min, once the filter is compiled)
"""

from __future__ import annotations

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import broad_trials, machine_line, up_in_sensor
from broad_heldout import reference_up, up_from_fused

REST_DPS = 2.0
SLOW_DPS = 60.0
REF_BIAS_MAX_DPS = 10.0
GRAVITY_BAND = 0.02  # |a| within 2 % of g: the force is gravity
G0_MPS2 = 9.80665


def tilt_error_deg(up_est: np.ndarray, up_ref: np.ndarray) -> np.ndarray:
    c = np.clip(np.sum(up_est * up_ref, axis=1) / np.linalg.norm(up_est, axis=1), -1.0, 1.0)
    return np.degrees(np.arccos(c))


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    k = np.ones(n) / n
    return np.convolve(x, k, mode="same")


def reference_bias_dps(z: dict) -> np.ndarray:
    """The gyro's mean bias as the optical reference sees it: the mean of the gyro reading minus
    the reference's own rate (successive reference quaternions, sensor axes), over the samples
    turning slower than REF_BIAS_MAX_DPS (1 s average; rest included): where the rate is fast, the
    reference's timing and the gyro's scale errors swamp a bias of 0.01 deg/s."""
    from scipy.spatial.transform import Rotation

    q = z["ref_quat"]
    fs = 1.0 / (z["t"][1] - z["t"][0])
    ok = np.isfinite(q).all(axis=1)
    rate_dps = moving_average(np.degrees(np.linalg.norm(z["gyr"], axis=1)), int(fs))
    use = ok[:-1] & ok[1:] & (rate_dps[:-1] < REF_BIAS_MAX_DPS)
    rot = Rotation.from_quat(np.where(ok[:, None], q, np.array([1.0, 0.0, 0.0, 0.0]))[:, [1, 2, 3, 0]])
    w_ref = (rot[:-1].inv() * rot[1:]).as_rotvec() * fs  # the rate over [k, k+1], sensor axes
    w_gyro = 0.5 * (z["gyr"][:-1] + z["gyr"][1:])
    return np.degrees(np.mean((w_gyro - w_ref)[use], axis=0))


def class_masks(z: dict) -> dict[str, np.ndarray]:
    fs = 1.0 / (z["t"][1] - z["t"][0])
    rate_dps = moving_average(np.degrees(np.linalg.norm(z["gyr"], axis=1)), int(0.5 * fs))
    gravity = np.abs(np.linalg.norm(z["acc"], axis=1) / G0_MPS2 - 1.0) <= GRAVITY_BAND
    moving, slow = rate_dps >= REST_DPS, rate_dps < SLOW_DPS
    return {
        "rest": ~moving,
        "slow, norm(a) ~ g": moving & slow & gravity,
        "slow, accelerating": moving & slow & ~gravity,
        "fast, norm(a) ~ g": ~slow & gravity,
        "fast, accelerating": ~slow & ~gravity,
    }


def sensitivity(classes) -> None:
    """The pooled per-class RMSE of the batch path with one constant moved by a factor: does the
    slow-motion gap close by weighing the averaged force more (smaller motion floor, shorter
    average), and what does that cost in fast motion? Not a tuning: every trial is in it."""
    from dataclasses import replace

    from fusion.attitude import FilterParams
    from fusion.pipeline import fuse
    from fusion.samples import Samples

    base = FilterParams()
    trials = list(broad_trials())
    print("\n### Sensitivity, all 8 trials pooled (deg; for the diagnosis only, not a held-out figure)\n")
    print("| batch with | mean of trials | " + " | ".join(classes) + " |")
    print("|---|---|" + "---|" * len(classes))
    for name, factor in (("defaults", 1.0), ("motion_acc_g", 0.5), ("motion_acc_g", 0.25), ("smooth_lowpass_s", 0.5)):
        params = base if name == "defaults" else replace(base, **{name: getattr(base, name) * factor})
        totals = {c: [0.0, 0.0, 0] for c in classes}
        per_trial = []
        for _, z in trials:
            samples = Samples(t_s=z["t"], gyro_rps=z["gyr"], acc_mps2=z["acc"], mag_ut=z["mag"])
            up_ref, mv = reference_up(z), z["movement"].astype(bool)
            err = tilt_error_deg(up_from_fused(fuse(samples, smooth=True, params=params)), up_ref)
            ok = mv & np.isfinite(err)
            per_trial.append(np.sqrt(np.mean(err[ok] ** 2)))
            for c, m in class_masks(z).items():
                sel = ok & m
                totals[c][0] += float(np.sum(err[sel] ** 2))
                totals[c][2] += int(sel.sum())
        label = name if name == "defaults" else f"{name} x {factor:g}"
        cells = [f"{np.sqrt(v[0] / v[2]):.3f}" for v in totals.values()]
        print(f"| {label} | {np.mean(per_trial):.3f} | " + " | ".join(cells) + " |", flush=True)


def main() -> None:
    from vqf import offlineVQF

    from fusion.estimation import estimate
    from fusion.pipeline import fuse
    from fusion.samples import Samples

    print(machine_line() + "\n")
    classes = ("rest", "slow, norm(a) ~ g", "slow, accelerating", "fast, norm(a) ~ g", "fast, accelerating")
    print("### Tilt RMSE by motion class (deg, mrec batch / offline VQF; share of the trial's squared error, mrec)\n")
    print(
        "| trial | all | "
        + " | ".join(classes)
        + " | bias mrec (deg/s) | bias vqf (deg/s) | RMS bias diff (deg/s) | reference bias (deg/s) "
        "| mean bias off the reference's, mrec / vqf (deg/s) |"
    )
    print("|---|---|" + "---|" * (len(classes) + 5))
    totals = {c: [0.0, 0.0, 0] for c in classes}
    for trial, z in broad_trials():
        fs = 1.0 / (z["t"][1] - z["t"][0])
        samples = Samples(t_s=z["t"], gyro_rps=z["gyr"], acc_mps2=z["acc"], mag_ut=z["mag"])
        up_ref, mv = reference_up(z), z["movement"].astype(bool)
        err_m = tilt_error_deg(up_from_fused(fuse(samples, smooth=True)), up_ref)
        g, a, m = (np.ascontiguousarray(x) for x in (z["gyr"], z["acc"], z["mag"]))
        vo = offlineVQF(g, a, m, 1 / fs)
        err_v = tilt_error_deg(up_in_sensor(vo["quat6D"], a, slice(0, int(fs))), up_ref)
        masks = class_masks(z)
        ok = mv & np.isfinite(err_m) & np.isfinite(err_v)
        total = float(np.sum(err_m[ok] ** 2))
        cells = [f"{np.sqrt(np.mean(err_m[ok] ** 2)):.3f} / {np.sqrt(np.mean(err_v[ok] ** 2)):.3f}"]
        for c in classes:
            sel = ok & masks[c]
            if not sel.any():
                cells.append("-")
                continue
            em, ev = float(np.sum(err_m[sel] ** 2)), float(np.sum(err_v[sel] ** 2))
            totals[c][0] += em
            totals[c][1] += ev
            totals[c][2] += int(sel.sum())
            cells.append(
                f"{np.sqrt(em / sel.sum()):.3f} / {np.sqrt(ev / sel.sum()):.3f} ({100 * em / total:.0f} %, n {sel.sum()})"
            )
        est = estimate(z["t"], g, a, m, smooth_pass=True)
        bm = np.degrees(est.gyro_drift_rps[mv])
        bv = np.degrees(vo["bias"][mv])
        b_ref = reference_bias_dps(z)
        cells += [
            "(" + ", ".join(f"{x:+.3f}" for x in bm.mean(axis=0)) + ")",
            "(" + ", ".join(f"{x:+.3f}" for x in bv.mean(axis=0)) + ")",
            f"{np.sqrt(np.mean(np.sum((bm - bv) ** 2, axis=1))):.3f}",
            "(" + ", ".join(f"{x:+.3f}" for x in b_ref) + ")",
            f"{np.linalg.norm(bm.mean(axis=0) - b_ref):.3f} / {np.linalg.norm(bv.mean(axis=0) - b_ref):.3f}",
        ]
        print(f"| {trial[:2]} | " + " | ".join(cells) + " |", flush=True)
    pooled_row("all 8, pooled", totals)
    sensitivity(classes)


def pooled_row(label: str, totals: dict) -> None:
    print(
        f"| {label} | | "
        + " | ".join(f"{np.sqrt(v[0] / v[2]):.3f} / {np.sqrt(v[1] / v[2]):.3f} (n {v[2]})" for v in totals.values())
        + " | | | | | |"
    )


if __name__ == "__main__":
    main()
