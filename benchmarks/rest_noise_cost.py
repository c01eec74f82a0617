"""What learning the gyro's noise at rest (fusion.stillness.RestNoise) costs the forward paths, in one process.

An A/B against main (benchmarks/fusion_speed_ab.py) compares the learning forward filter with one
that keeps the default figure: on a recording that stands still the filter itself then does other
work (with the learnt figure its rest detector accepts the samples: more updates a sample). Here,
alternated run by run in one process on fusion_speed_ab's two recordings (its moving one, and one
standing still with the board's gyro noise), by CPU time (time.process_time):
- learning: `ChunkedFusion(FilterParams())` and `fuse(smooth=False)`;
- the learnt figure given from the start (`gyro_noise_from_rest=False`): the same filter's work
  without the estimator (it differs only before the figure is learnt, the first ~12 s);
- the default figure as given (main's numbers);
- `RestNoise.feed` alone over the whole recording.

Run: .venv/bin/python benchmarks/rest_noise_cost.py [--rounds 15]
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import numpy as np


def main() -> None:
    import fusion_speed

    from fusion.attitude import FilterParams
    from fusion.chunked import ChunkedFusion
    from fusion.pipeline import fuse
    from fusion.samples import Samples
    from fusion.stillness import RestNoise

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--samples", type=int, default=360_000)
    args = ap.parse_args()
    n, rate = args.samples, 100.0
    t, w, acc, mag, _ = fusion_speed.recording(n, rate)
    rng = np.random.default_rng(2)
    recordings = {
        "moving (fusion_speed.recording)": Samples(t_s=t, gyro_rps=w, acc_mps2=acc, mag_ut=mag),
        "standing still, the board's gyro noise": Samples(
            t_s=t,
            gyro_rps=rng.normal(0.0, math.radians(0.1) * math.sqrt(rate), (n, 3)),
            acc_mps2=np.array([0.0, 0.0, 9.80665]) + rng.normal(0.0, 0.01, (n, 3)),
            mag_ut=mag,
        ),
    }
    print(
        f"{n:,} samples at {rate:g} Hz, {args.rounds} rounds alternated; load {os.getloadavg()[0]:.1f}, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n"
    )
    print(
        "| recording | job | learning (ms CPU, median) | learnt figure given | default given | learning / learnt given | RestNoise.feed alone (ms) |"
    )
    print("|---|---|---|---|---|---|---|")
    for name, s in recordings.items():
        probe = ChunkedFusion(FilterParams())
        probe.push(s)
        learnt = replace(FilterParams(), gyro_noise_density=probe.gyro_noise_density, gyro_noise_from_rest=False)
        given = FilterParams(gyro_noise_from_rest=False)
        for job, run in (
            ("ChunkedFusion", lambda p: ChunkedFusion(p).push(s)),
            ("fuse(smooth=False)", lambda p: fuse(s, smooth=False, params=p)),
        ):
            times: dict[str, list[float]] = {"learning": [], "learnt": [], "given": []}
            for p in (FilterParams(), learnt, given):
                run(p)  # warm
            for _ in range(args.rounds):
                for key, p in (("learning", FilterParams()), ("learnt", learnt), ("given", given)):
                    c0 = time.process_time()
                    run(p)
                    times[key].append(time.process_time() - c0)
            feed = []
            for _ in range(args.rounds):
                c0 = time.process_time()
                RestNoise(given.gyro_noise_density).feed(s.t_s, s.gyro_rps, s.acc_mps2)
                feed.append(time.process_time() - c0)
            med = {k: 1e3 * statistics.median(v) for k, v in times.items()}
            print(
                f"| {name} | {job} | {med['learning']:.1f} | {med['learnt']:.1f} | {med['given']:.1f} | "
                f"{med['learning'] / med['learnt']:.3f} | {1e3 * statistics.median(feed):.1f} |",
                flush=True,
            )
    print(f"\nload after {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
