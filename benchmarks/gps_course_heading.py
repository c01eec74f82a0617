"""Heading where the magnetometer cannot give it: the GPS course in the heading filter (issue 13.2).

Scenarios (simulator, seed 1, the board calibrated from its own cube session):
- mountain-road without its magnetometer (mag NaN: an IMU + GPS logger);
- mountain-road with a long magnetic disturbance at speed (minutes of a steel-decked road, added
  here, not to the committed scenario);
- storage-box with the box at a mount yaw of 90 and 180 deg on the truck and the ship;
- aircraft-climbs as it is (the course is no heading in the air: it must not pull it).
Per scenario, batch (smooth) and live (forward), heading error against truth after the first 10 s:
RMSE and max over the samples with a heading, and the share of samples with one ("shown").
Run: nice -n 10 .venv/bin/python benchmarks/gps_course_heading.py [--rate 5] [--only NAME]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np

from benchmarks.accuracy import SIM_SEED, _truth_for, board_calibration, machine_line

LONG_DISTURBANCE_S = 1200.0  # the added disturbance's length
LONG_DISTURBANCE_NWU_UT = (18.0, -12.0, 15.0)  # a steel deck's field: well off the Earth's norm and dip


def _with_long_disturbance(builder):
    """The scenario with a LONG_DISTURBANCE_S disturbance starting 10 % into the recording."""
    from simulator.events import MagDisturbance

    def build(seed, scale):
        spec = builder(seed, scale)
        traj = spec.trajectory
        t0 = traj.t_knots[0] + 0.1 * (traj.t_knots[-1] - traj.t_knots[0])
        traj.mag_disturbances.append(
            MagDisturbance(t0, t0 + LONG_DISTURBANCE_S, LONG_DISTURBANCE_NWU_UT, name="steel deck")
        )
        return spec

    return build


def simulate_variant(name: str, rate_hz: float):
    """(simulation, drop_mag) for a variant name of this benchmark."""
    import simulator.scenarios as sc
    from simulator import simulate

    saved = dict(sc.BUILDERS), sc.TRUCK, sc.SHIP
    try:
        if name == "mountain-road, long disturbance":
            sc.BUILDERS["mountain-road"] = _with_long_disturbance(saved[0]["mountain-road"])
            return simulate("mountain-road", seed=SIM_SEED, rate_hz=rate_hz), False
        if name.startswith("storage-box, mount yaw"):
            yaw = float(name.rsplit(" ", 2)[-2])
            sc.TRUCK = replace(sc.TRUCK, mount_yaw_deg=yaw)
            sc.SHIP = replace(sc.SHIP, mount_yaw_deg=yaw)
            return simulate("storage-box", seed=SIM_SEED, rate_hz=rate_hz), False
        if name == "mountain-road, no magnetometer":
            return simulate("mountain-road", seed=SIM_SEED, rate_hz=rate_hz), True
        return simulate(name, seed=SIM_SEED, rate_hz=rate_hz), False
    finally:
        sc.BUILDERS.clear()
        sc.BUILDERS.update(saved[0])
        sc.TRUCK, sc.SHIP = saved[1], saved[2]


def heading_errors(sim, calibration, smooth: bool, drop_mag: bool) -> np.ndarray:
    """Heading minus truth (deg, wrapped; NaN where no heading is given), every segment after 10 s."""
    from fusion.attitude import FilterParams
    from fusion.conversion import samples_from_segment
    from fusion.pipeline import fuse

    errs = []
    for seg in sim.segments:
        samples = samples_from_segment(seg, calibration)
        if drop_mag:
            samples = replace(samples, mag_ut=None)
        res = fuse(samples, smooth=smooth, params=FilterParams.for_board(seg.rate_hz))
        truth = _truth_for(sim.truth, seg)
        d = (res["heading_deg"] - truth["heading_deg"] + 180.0) % 360.0 - 180.0
        errs.append(d[res["t_s"] >= 10.0])
    return np.concatenate(errs)


VARIANTS = (
    "mountain-road, no magnetometer",
    "mountain-road, long disturbance",
    "storage-box, mount yaw 90 deg",
    "storage-box, mount yaw 180 deg",
    "aircraft-climbs",
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=5.0)
    ap.add_argument("--only", choices=VARIANTS)
    args = ap.parse_args()
    print(machine_line())
    print("\n| scenario | rate | path | samples | shown | heading RMSE | heading max |\n|---|---|---|---|---|---|---|")
    cal = board_calibration()
    for name in [args.only] if args.only else VARIANTS:
        t0 = time.process_time()
        sim, drop_mag = simulate_variant(name, args.rate)
        for smooth, path in ((True, "batch"), (False, "live")):
            e = heading_errors(sim, cal, smooth, drop_mag)
            shown = np.isfinite(e)
            rmse = float(np.sqrt(np.mean(e[shown] ** 2))) if shown.any() else float("nan")
            mx = float(np.max(np.abs(e[shown]))) if shown.any() else float("nan")
            print(
                f"| {name} | {args.rate:g} Hz | {path} | {e.size} | {shown.mean():.1%} | {rmse:.2f} | {mx:.2f} |",
                flush=True,
            )
        print(f"  {name}: {time.process_time() - t0:.0f} s CPU, load {os.getloadavg()[0]:.1f}", file=sys.stderr)
    print(f"\n{machine_line()}")


if __name__ == "__main__":
    main()
