"""Issue 13: a car standing still on a slope. The accelerometer then reads gravity and nothing
else, so within a few seconds of stopping the tilt must be within 0.2 deg of the accelerometer's
(the direction of its mean specific force over the stop), and stay there until the car moves
(at rest by the truth: no velocity, no acceleration).

The prototype's standing-still mode (rest detected and the last two fixes under 0.2 m/s: the
sample itself with the accelerometer's white noise, no GPS compensation; docs/fusion.md) meets
it in all eight cases, so the strict xfail marks went; the filter before it was 0.46-0.59 deg
batch and 1.3-2.7 deg live off (docs/benchmarks/fusion.md).
"""

import numpy as np
import pytest

import simulator
from fusion.conversion import samples_from_segment
from fusion.pipeline import fuse_segment

SEED = 3
SETTLE_S = 5.0  # "a few seconds" after the car has come to rest
TOLERANCE_DEG = 0.2


def _up(roll_deg, pitch_deg):
    r, p = np.deg2rad(roll_deg), np.deg2rad(pitch_deg)
    return np.stack([np.sin(p), np.cos(p) * np.sin(r), np.cos(p) * np.cos(r)], axis=-1)


@pytest.mark.parametrize("smooth", [pytest.param(True, id="batch"), pytest.param(False, id="live")])
@pytest.mark.parametrize("rate_hz", [5.0, 100.0])
@pytest.mark.parametrize("scenario", ["mountain-road", "hilly-road"])
def test_tilt_at_rest_on_a_slope_converges_to_the_accelerometers(road_calibration, scenario, rate_hz, smooth):
    sim = simulator.simulate(scenario, seed=SEED, duration_scale=0.25, rate_hz=rate_hz)
    (seg,) = sim.segments
    t = seg.sensors["tick"] / rate_hz  # seconds since power-on, as the phases
    acc = samples_from_segment(seg, road_calibration).acc_mps2
    # at rest by the truth: no velocity and no acceleration (the smooth pull-away begins within
    # the last knot of a stop phase, when the car's specific force is no longer gravity alone)
    truth = {
        k: np.asarray(sim.truth[k])[np.searchsorted(sim.truth["tick"], seg.sensors["tick"])]
        for k in ("vel_enu_mps", "acc_enu_mps2")
    }
    at_rest = (np.linalg.norm(truth["vel_enu_mps"], axis=1) < 0.01) & (
        np.linalg.norm(truth["acc_enu_mps2"], axis=1) < 0.01
    )
    out = fuse_segment(seg, road_calibration, smooth=smooth)
    up = _up(out["roll_deg"], out["pitch_deg"])
    stops = [(a, b) for name, a, b in sim.phases if name.startswith("stopped") and b - a >= 20.0]
    assert len(stops) == 2
    worst = []
    for a, b in stops:
        still = (t >= a + 1.0) & (t <= b) & at_rest
        g = acc[still].mean(axis=0)
        tilt_deg = np.rad2deg(np.arccos(np.clip(g[2] / np.linalg.norm(g), -1.0, 1.0)))
        assert tilt_deg > 4.5  # a real slope (5.4-6 deg here)
        settled = (t >= a + SETTLE_S) & (t <= b) & at_rest
        assert settled.sum() >= 10.0 * rate_hz  # most of the stop
        off = np.rad2deg(np.arccos(np.clip(up[settled] @ (g / np.linalg.norm(g)), -1.0, 1.0)))
        assert np.isfinite(off).all()
        worst.append(float(off.max()))
    assert max(worst) <= TOLERANCE_DEG, f"tilt off the accelerometer's by up to {max(worst):.2f} deg at rest"
