"""Issue 13: the batch's pitch as the car pulls away from a stop on the slope (hilly road, a
quarter of its length, 6 deg stops).

Standing still the specific force is gravity alone (docs/fusion.md, "Standing still"). The
batch's fixes say "standing" at every sample of its speed profile's stop; the filter took a fix
as speaking for 1.5 s, so for up to 1.5 s of the pull-away the force (the car's acceleration
growing smoothly, below the leave threshold) was still taken for gravity with the accelerometer's
white noise, and the smoother carried that into the stop's end: pitch RMSE over the first 15 s of
accelerating after a stop 0.60 deg at 100 Hz (0.25 at 5 Hz). A fix now speaks until the next one
is due (1.5 of its interval): 0.28 and 0.20.
"""

import numpy as np
import pytest

import simulator
from fusion.pipeline import fuse_segment

SEED = 3
BOUND_DEG = 0.4


@pytest.mark.parametrize("rate_hz", [5.0, 100.0])
def test_batch_pitch_while_pulling_away_from_a_stop_on_the_slope(road_calibration, rate_hz):
    sim = simulator.simulate("hilly-road", seed=SEED, duration_scale=0.25, rate_hz=rate_hz)
    (seg,) = sim.segments
    idx = np.searchsorted(sim.truth["tick"], seg.sensors["tick"])
    t = seg.sensors["tick"] / rate_hz  # since power-on, as the phases
    vel = np.asarray(sim.truth["vel_enu_mps"])[idx]
    accelerating = np.gradient(np.hypot(vel[:, 0], vel[:, 1]), t) > 0.5
    pulling_away = np.zeros_like(accelerating)
    stops = [b for name, a, b in sim.phases if name.startswith("stopped")]
    assert len(stops) == 2
    for b in stops:
        pulling_away |= (t >= b) & (t <= b + 15.0) & accelerating
    assert pulling_away.sum() >= 5 * rate_hz
    out = fuse_segment(seg, road_calibration, smooth=True)
    err = out["pitch_deg"][pulling_away] - np.asarray(sim.truth["pitch_deg"])[idx][pulling_away]
    rmse = float(np.sqrt(np.mean(err**2)))
    assert rmse <= BOUND_DEG, f"pitch RMSE {rmse:.2f} deg pulling away"
