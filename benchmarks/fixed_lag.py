"""How far the windowed (fixed-lag) smoothed path is from the whole-file one, by lag.

`mrec fuse --csv` fuses a long file in overlapping windows (fusion.windowed): each chunk with
`lead_s` before it and `lag_s` after it. This runs the same samples both ways and prints the
largest difference of every output over all rows, for a range of lags (lead = lag), on the
simulator's scenarios (GPS, pitot, slopes) and on the 8 real BROAD trials. The chunks are
CHUNK_S long (far shorter than the CLI's 65,536 rows), so a file has many window edges: the
figures are the worst case of many cuts, not of one. LAG_S and LEAD_S in fusion/windowed.py are
chosen from this table, and TOLERANCE is what it shows at that lag.
The windows get the pitot's zero from a first pass over the chunks, as the CLI does
(fusion.windowed.learn_dp_zero_in_chunks).
Run: .venv/bin/python benchmarks/fixed_lag.py [--lags 10 30 60 120] [--only broad|simulator]
     [--scenarios aircraft aircraft-climbs] [--seeds 1 2 3] [--scales 0.5 1 2]
Results: docs/benchmarks/fusion.md ("Fixed-lag smoothing").
"""

from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np
from accuracy import SIM_SEED, broad_trials, machine_line

CHUNK_S = 30.0
ANGLES = ("roll_deg", "pitch_deg", "heading_deg", "course_deg")
COLUMNS = ("roll_deg", "pitch_deg", "heading_deg", "alt_m", "airspeed_mps", "east_m", "north_m", "speed_mps")
SCENARIOS = ("car-figure8", "aircraft", "storage-box", "hilly-road", "aircraft-climbs", "mountain-road")


def chunks_of(samples, chunk_s: float):
    from fusion.samples import slice_samples

    t = samples.t_s
    edges = np.searchsorted(t, np.arange(t[0], t[-1] + chunk_s, chunk_s), side="left")
    edges = np.unique(np.concatenate([edges, [len(t)]]))
    for a, b in zip(edges[:-1], edges[1:]):
        yield slice_samples(samples, int(a), int(b))


def differences(whole: dict, windowed: dict) -> dict[str, float]:
    """The largest |difference| per column (angles wrapped); inf where one has a value the other lacks."""
    out = {}
    for c in COLUMNS:
        a, b = whole[c], windowed[c]
        fa, fb = np.isfinite(a), np.isfinite(b)
        if not fa.any() and not fb.any():
            continue
        if (fa != fb).any():
            out[c] = float("inf")
            continue
        d = a[fa] - b[fa]
        if c in ANGLES:
            d = (d + 180.0) % 360.0 - 180.0
        out[c] = float(np.max(np.abs(d))) if d.size else 0.0
    return out


def compare(name: str, samples, lags, params=None, chunk_s: float = CHUNK_S) -> None:
    from fusion.pipeline import fuse
    from fusion.windowed import fuse_in_windows, learn_dp_zero_in_chunks

    whole = fuse(samples, smooth=True, params=params)
    dp_zero = learn_dp_zero_in_chunks(chunks_of(samples, chunk_s))  # the CLI's first pass (None without a pitot)
    for lag in lags:
        chunks = chunks_of(samples, chunk_s)
        parts = list(fuse_in_windows(chunks, lag_s=lag, lead_s=lag, params=params, dp_zero=dp_zero))
        windowed = {c: np.concatenate([p[c] for p in parts]) for c in COLUMNS}
        d = differences(whole, windowed)
        cells = " | ".join(f"{d[c]:.2g}" if c in d else "" for c in COLUMNS)
        print(f"| {name} | {len(samples):,} | {lag:g} | {cells} |", flush=True)


def simulator_samples(scenarios=SCENARIOS, seeds=(SIM_SEED,), scales=(1.0,)):
    """(name, samples, params) of every segment of each scenario at each seed and duration scale."""
    from fusion.attitude import FilterParams
    from fusion.conversion import samples_from_segment
    from simulator import simulate

    for scenario in scenarios:
        for seed in seeds:
            for scale in scales:
                sim = simulate(scenario, seed=seed, duration_scale=scale)
                tag = "" if (seeds, scales) == ((SIM_SEED,), (1.0,)) else f" s{seed} x{scale:g}"
                for seg in sim.segments:
                    if seg.n_records > 0:
                        yield (
                            f"{scenario}{tag} seg {seg.segment_index}",
                            samples_from_segment(seg, None),
                            FilterParams.for_board(seg.rate_hz),
                        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lags", type=float, nargs="+", default=[10.0, 30.0, 60.0, 120.0])
    ap.add_argument("--only", choices=("broad", "simulator"))
    ap.add_argument("--scenarios", nargs="+", choices=SCENARIOS, default=SCENARIOS, help="the simulator's, by name")
    ap.add_argument("--chunk-s", type=float, default=CHUNK_S, help="the chunks' length, s")
    ap.add_argument("--seeds", type=int, nargs="+", default=[SIM_SEED], help="the simulator's seeds")
    ap.add_argument("--scales", type=float, nargs="+", default=[1.0], help="the scenarios' duration scales")
    a = ap.parse_args()
    print(machine_line())
    print(
        f"# chunks of {a.chunk_s:g} s; lead = lag; largest |windowed - whole file| over all rows (inf: a value one lacks)"
    )
    print("| samples | rows | lag s | " + " | ".join(COLUMNS) + " |")
    print("|---|---:|---:|" + "---:|" * len(COLUMNS))
    t0 = time.perf_counter()
    if a.only in (None, "simulator"):
        for name, samples, params in simulator_samples(a.scenarios, tuple(a.seeds), tuple(a.scales)):
            compare(name, samples, a.lags, params, a.chunk_s)
    if a.only in (None, "broad"):
        from fusion.samples import Samples

        for trial, z in broad_trials():
            compare(
                f"BROAD {trial[:2]}",
                Samples(t_s=z["t"], gyro_rps=z["gyr"], acc_mps2=z["acc"], mag_ut=z["mag"]),
                a.lags,
                chunk_s=a.chunk_s,
            )
    print(f"# {time.perf_counter() - t0:.0f} s, load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
