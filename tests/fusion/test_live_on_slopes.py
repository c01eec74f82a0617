"""Issue 13: the live (forward) filter on the mountain road, a quarter of its length (hairpins,
braking into them on 10 % grades, stops on the slope, a tunnel without GPS).

Before the GPS velocity difference (fusion.attitude._velocity_difference) the live filter
subtracted a GPS acceleration differenced from 1 Hz fixes, a second late, from a force averaged
with 1.5 s of lag: on this slice roll RMSE 0.84 (5 Hz) and 1.09 deg (100 Hz), pitch 1.19 and
1.25. The velocity difference integrates the force over the same interval as the fixes' velocity
change, so braking, turns and climbs leave no lag: 0.33-0.34 roll, 0.63-0.76 pitch (the rest is
mostly the tunnel, where no fix says anything). Both paths also keep the same batch numbers.
"""

import numpy as np
import pytest

import simulator
from fusion.pipeline import fuse_segment

SEED = 3
SCALE = 0.25
ROLL_GOAL_DEG = 0.5  # issue 13's goal (at full length)
PITCH_BOUND_DEG = 1.0  # this slice's pitch: 1.19-1.25 before, 0.63-0.76 after


@pytest.mark.parametrize("rate_hz", [5.0, 100.0])
def test_live_tilt_on_the_mountain_road(road_calibration, rate_hz):
    sim = simulator.simulate("mountain-road", seed=SEED, duration_scale=SCALE, rate_hz=rate_hz)
    (seg,) = sim.segments
    idx = np.searchsorted(sim.truth["tick"], seg.sensors["tick"])
    out = fuse_segment(seg, road_calibration, smooth=False)
    late = out["t_s"] >= 10.0
    rmse = {}
    for k in ("roll", "pitch"):
        err = out[f"{k}_deg"][late] - np.asarray(sim.truth[f"{k}_deg"])[idx][late]
        assert np.isfinite(err).all()
        rmse[k] = float(np.sqrt(np.mean(err**2)))
    assert rmse["roll"] <= ROLL_GOAL_DEG, rmse
    assert rmse["pitch"] <= PITCH_BOUND_DEG, rmse
