"""Issue 13, the diagnosis: where the tilt error on slopes comes from, measured on the stress
scenarios (mountain road, hilly road) at 5 and 100 Hz, through the public entry points only
(`fuse_segment`, `fuse`, `StreamingFusion`), so it runs unchanged on any filter behind them.

1. Error by condition: moving on steep and on gentle grades, braking and accelerating, turning,
   without GPS, standing still; and how much of the true pitch shows up as pitch error (the
   least-squares slope of error against pitch; issue 13 reported -0.57).
2. The same with ideal sensors (the truth's record means of rate and specific force, the
   board's own GPS fixes): what is left is the method's, not the sensors'.
3. At rest on the slopes: how far the tilt is from the accelerometer's (the direction of the
   mean specific force over the stop) 1, 3, 5 and 10 s after the car stops and at worst until
   it moves; the goal is 0.2 deg within a few seconds.
4. Inside the live filter (`StreamingFusion`, = the forward pass): how much of each stop it
   detects as rest, and its gyro-drift estimate against the board's true residual drift.

Run: .venv/bin/python benchmarks/slope_diagnosis.py   (about 5 min)
"""

from __future__ import annotations

import dataclasses
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import SCALE, SIM_SEED, board_calibration, machine_line

ROADS = ("mountain-road", "hilly-road")
RATES = (5.0, 100.0)
STOP_MIN_S = 20.0


def up_vectors(roll_deg, pitch_deg) -> np.ndarray:
    r, p = np.deg2rad(roll_deg), np.deg2rad(pitch_deg)
    return np.stack([np.sin(p), np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)], axis=-1)


@dataclasses.dataclass
class Run:
    """One scenario at one rate: the board's samples, the truth at each sample, the conditions."""

    name: str
    rate_hz: float
    sim: object
    samples: object
    t_s: np.ndarray  # since power-on (the phases' clock)
    truth: dict
    conditions: dict

    @classmethod
    def make(cls, name: str, rate_hz: float, calibration) -> Run:
        from fusion.conversion import samples_from_segment
        from simulator import simulate

        sim = simulate(name, seed=SIM_SEED, duration_scale=SCALE, rate_hz=rate_hz)
        (seg,) = sim.segments  # the stress scenarios are one manual session
        idx = np.searchsorted(sim.truth["tick"], seg.sensors["tick"])
        truth = {
            k: np.asarray(v)[idx] for k, v in sim.truth.items() if np.ndim(v) >= 1 and len(v) == len(sim.truth["tick"])
        }
        t = seg.sensors["tick"] / rate_hz
        samples = samples_from_segment(seg, calibration)
        v = truth["vel_enu_mps"]
        speed = np.hypot(v[:, 0], v[:, 1])
        dv = np.gradient(speed, t)
        fixes = t[np.isfinite(samples.gps_speed_mps)]
        j = np.clip(np.searchsorted(fixes, t), 1, len(fixes) - 1)
        gap = np.minimum(np.abs(t - fixes[j - 1]), np.abs(fixes[j] - t))
        late = (t - t[0]) >= 10.0
        moving = speed > 0.05
        pitch = truth["pitch_deg"]
        conditions = {
            "all": late,
            "moving, grade > 4 deg": late & moving & (np.abs(pitch) > 4.0),  # either way
            "moving, grade < 2 deg": late & moving & (np.abs(pitch) < 2.0),
            "braking or accelerating > 0.5 m/s^2": late & (np.abs(dv) > 0.5),
            "turning > 5 deg/s": late & (np.abs(truth["gyro_rps"][:, 2]) > np.radians(5.0)),
            "no GPS fix for > 3 s": late & (gap > 3.0),
            "standing still": late & ~moving,
        }
        return cls(name, rate_hz, sim, samples, t, truth, conditions)

    def standing(self) -> np.ndarray:
        """Standing by the truth: no velocity and no acceleration (below 0.01 m/s and m/s^2)."""
        v, a = self.truth["vel_enu_mps"], self.truth["acc_enu_mps2"]
        return (np.linalg.norm(v, axis=1) < 0.01) & (np.linalg.norm(a, axis=1) < 0.01)

    def stops(self):
        return [(a, b) for n, a, b in self.sim.phases if n.startswith("stopped") and b - a >= STOP_MIN_S]


def pitch_leak(err_deg: np.ndarray, pitch_deg: np.ndarray, mask: np.ndarray) -> float:
    """Least-squares slope of the pitch error against the true pitch."""
    return float(np.polyfit(pitch_deg[mask], err_deg[mask], 1)[0])


def by_condition(run: Run, out: dict) -> list[str]:
    ep = out["pitch_deg"] - run.truth["pitch_deg"]
    er = out["roll_deg"] - run.truth["roll_deg"]
    cells = []
    for mask in run.conditions.values():
        cells.append(
            f"{np.sqrt(np.nanmean(ep[mask] ** 2)):.2f} / {np.sqrt(np.nanmean(er[mask] ** 2)):.2f}"
            if mask.any()
            else "-"
        )
    cells.append(f"{pitch_leak(ep, run.truth['pitch_deg'], run.conditions['all']):+.3f}")
    return cells


def at_rest(run: Run, out: dict) -> list[list[str]]:
    """Per stop: its slope and length, the tilt's distance from the accelerometer's after 1, 3, 5,
    10 s, and the worst from 5 s on while the car stands.

    Standing is the truth's (no velocity and no acceleration, as tests/fusion/test_rest_on_slope.py
    says it): a "stopped" phase of the simulator ends with the first tenths of a second of the
    pull-away, whose force is no longer gravity alone (the mountain road's 198 s stop at 100 Hz was
    0.21 deg off there, 0.12 at worst while standing)."""
    up = up_vectors(out["roll_deg"], out["pitch_deg"])
    standing = run.standing()
    rows = []
    for a, b in run.stops():
        still = (run.t_s >= a + 1.0) & (run.t_s <= b) & standing
        g = run.samples.acc_mps2[still].mean(axis=0)
        g /= np.linalg.norm(g)
        off = np.rad2deg(np.arccos(np.clip(up @ g, -1.0, 1.0)))
        at = [off[min(np.searchsorted(run.t_s, a + d), len(off) - 1)] for d in (1.0, 3.0, 5.0, 10.0)]
        worst = off[(run.t_s >= a + 5.0) & (run.t_s <= b) & standing].max()
        rows.append(
            [
                f"{np.rad2deg(np.arctan(np.linalg.norm(g[:2]) / g[2])):.1f} deg",
                f"{b - a:.0f} s",
                *(f"{x:.2f}" for x in at),
                f"**{worst:.2f}**",
            ]
        )
    return rows


def live_internals(run: Run) -> list[str]:
    """Rest flags and drift of StreamingFusion (the live filter) over the stops."""
    from fusion.attitude import FilterParams
    from fusion.stream import StreamingFusion

    s = run.samples
    sf = StreamingFusion(FilterParams.for_board(run.rate_hz))
    rest = np.zeros(len(s), bool)
    drift = np.zeros((len(s), 3))
    gps = np.where(np.isfinite(s.gps_speed_mps), s.gps_speed_mps, np.nan)
    for k in range(len(s)):
        r = sf.update(s.t_s[k], s.gyro_rps[k], s.acc_mps2[k], None, gps[k])
        rest[k] = r["at_rest"]
        drift[k] = r["gyro_drift_dps"]
    # the board's true residual drift after calibration: calibrated gyro minus the true inertial rate
    residual = np.rad2deg(s.gyro_rps - run.truth["inertial_rate_mean_rps"])
    stops = run.stops()
    frac = [float(rest[(run.t_s >= a + 3.0) & (run.t_s <= b)].mean()) for a, b in stops]
    late = run.conditions["all"]
    w = max(1, int(60 * run.rate_hz))
    true_drift = np.array([np.convolve(residual[:, i], np.ones(w) / w, mode="same") for i in range(3)]).T
    err = np.abs(drift - true_drift)[late]
    return [
        ", ".join(f"{f:.0%}" for f in frac),
        f"{err[:, :2].max():.2f}",
        f"{err[:, 2].max():.2f}",
        f"{np.percentile(err[:, 2], 50):.2f}",
    ]


def main() -> None:
    from fusion.pipeline import fuse, fuse_segment
    from fusion.samples import Samples

    print(machine_line() + "\n")
    cal = board_calibration()
    runs = [Run.make(name, rate, cal) for name in ROADS for rate in RATES]
    names = list(runs[0].conditions)
    print("### 1. Pitch / roll RMSE (deg) by condition, and the pitch error's slope against the true pitch\n")
    print("| scenario | rate | path | " + " | ".join(names) + " | error per deg of pitch |")
    print("|---|---|---|" + "---|" * (len(names) + 1))
    fused = {}
    for run in runs:
        (seg,) = run.sim.segments
        for smooth, path in ((True, "batch"), (False, "live")):
            out = fuse_segment(seg, cal, smooth=smooth)
            fused[(run.name, run.rate_hz, path)] = out
            print(
                f"| {run.name} | {run.rate_hz:g} Hz | {path} | " + " | ".join(by_condition(run, out)) + " |", flush=True
            )
    print(
        "\n### 2. The same with ideal sensors (truth record means of rate and specific force; the board's GPS fixes)\n"
    )
    print("| scenario | rate | path | " + " | ".join(names) + " | error per deg of pitch |")
    print("|---|---|---|" + "---|" * (len(names) + 1))
    from fusion.attitude import FilterParams

    for run in runs:
        ideal = Samples(
            t_s=run.samples.t_s,
            gyro_rps=run.truth["inertial_rate_mean_rps"],
            acc_mps2=run.truth["specific_force_mean_mps2"],
            gps_speed_mps=run.samples.gps_speed_mps,
        )
        for smooth, path in ((True, "batch"), (False, "live")):
            out = fuse(ideal, smooth=smooth, params=FilterParams.for_board(run.rate_hz))
            print(
                f"| {run.name} | {run.rate_hz:g} Hz | {path} | " + " | ".join(by_condition(run, out)) + " |", flush=True
            )
    print(
        "\n### 3. At rest on the slope: angle between the tilt and the accelerometer's (deg) after the car "
        "stopped; goal 0.2 within a few seconds\n"
    )
    print("| scenario | rate | path | slope | stop | 1 s | 3 s | 5 s | 10 s | worst from 5 s on |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for run in runs:
        for path in ("batch", "live"):
            for row in at_rest(run, fused[(run.name, run.rate_hz, path)]):
                print(f"| {run.name} | {run.rate_hz:g} Hz | {path} | " + " | ".join(row) + " |", flush=True)
    print(
        "\n### 4. Inside the live filter: share of each stop (from 3 s in) detected as rest; drift estimate minus "
        "the board's true residual drift (60 s mean), deg/s\n"
    )
    print(
        "| scenario | rate | rest detected at the stops | worst x/y drift error | worst z drift error | median z drift error |"
    )
    print("|---|---|---|---|---|---|")
    for run in runs:
        print(f"| {run.name} | {run.rate_hz:g} Hz | " + " | ".join(live_internals(run)) + " |", flush=True)


if __name__ == "__main__":
    main()
