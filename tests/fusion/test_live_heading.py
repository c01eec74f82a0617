"""Issue 13.2: the live heading equals the batch forward heading within 0.5 deg.

The batch (a dump, `fuse_segment(smooth=False)`) knows the first fix's declination from its first
sample; the live path (LiveFuser, StreamingFusion) learns it at the first fix, after its heading has
run on magnetic north. Before fusion.attitude._declination_change the new declination was weighed
in as a measurement (the heading filter's gain is small once settled), so the live heading stayed
the declination away from the batch's for minutes: on the simulator's car and roads, 5.9 deg at
Munich's declination, the whole segment long.
"""

from __future__ import annotations

import numpy as np
import pytest
from attitude_motion import tumbling

import simulator
from fusion.conversion import gps_sample_index, samples_from_segment
from fusion.pipeline import fuse, fuse_segment
from fusion.stream import LiveFuser, StreamingFusion

GOAL_DEG = 0.5  # issue 13.2


def _wrapped(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def test_a_declination_learnt_mid_stream_turns_the_heading_at_once():
    """From the sample the declination is set on, the stream's heading is the batch's with that
    declination from the start, not a filter slowly pulled toward it."""
    s, _ = tumbling(duration_s=40.0, noise=1.0)
    decl_deg = 12.0
    batch = fuse(s, smooth=False, declination_deg=decl_deg)
    live = StreamingFusion()
    switch = len(s) // 2  # 20 s in: the heading has long settled on magnetic north
    rows = []
    for k in range(len(s)):
        if k == switch:
            live.set_declination(decl_deg)
        rows.append(live.update(s.t_s[k], s.gyro_rps[k], s.acc_mps2[k], s.mag_ut[k]))
    heading = np.array([r["heading_deg"] for r in rows])
    before = _wrapped(heading[:switch] - batch["heading_deg"][:switch])
    after = _wrapped(heading[switch:] - batch["heading_deg"][switch:])
    assert np.nanmax(np.abs(before[len(before) // 2 :] + decl_deg)) < GOAL_DEG  # magnetic, not yet true
    assert np.nanmax(np.abs(after)) < 1e-6
    for c in ("roll_deg", "pitch_deg"):  # the tilt does not notice
        np.testing.assert_allclose([r[c] for r in rows], fuse(s, smooth=False)[c], rtol=0, atol=1e-9)


@pytest.mark.parametrize("scenario,scale", [("car-figure8", 0.3), ("hilly-road", 0.05)])
def test_live_heading_equals_the_batch_forward_heading(road_calibration, scenario, scale):
    """A board's records through LiveFuser in batches against the dump's forward pass: within 0.5
    deg from the first valid fix on (before it the live heading is magnetic: it cannot know where it
    is). Before the change: 5.7-5.8 deg in the first 10 s after the fix, 1.5-2.6 deg still later."""
    sim = simulator.simulate(scenario, seed=1, duration_scale=scale)
    seg = sim.segments[0]
    idx = gps_sample_index(seg)
    gps = {int(i): g for i, g in zip(idx, seg.gps) if i >= 0}
    assert gps, "the scenario's segment has fixes"
    t = seg.t_s()
    fuser = LiveFuser(board_serial=seg.board_serial, rate_hz=seg.rate_hz, calibration=road_calibration)
    rows = []
    for a in range(0, len(t), 7):  # the worker hands over a few records at a time
        b = min(len(t), a + 7)
        rows += fuser.push_many(t[a:b], seg.sensors[a:b], [gps.get(k) for k in range(a, b)])
    live = np.array([r["heading_deg"] for r in rows])
    batch = fuse_segment(seg, road_calibration, smooth=False)["heading_deg"]
    assert abs(fuser.declination_deg) > 2 * GOAL_DEG  # the case only shows where the declination is not ~0
    first_fix = int(np.flatnonzero(np.isfinite(samples_from_segment(seg, road_calibration).lat_deg))[0])
    d = _wrapped(live[first_fix:] - batch[first_fix:])
    shown = np.isfinite(batch[first_fix:])
    assert shown.mean() > 0.9
    assert np.all(np.isfinite(live[first_fix:][shown]))
    worst = float(np.max(np.abs(d[shown])))
    assert worst <= GOAL_DEG, worst
