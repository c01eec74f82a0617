"""Issue 13.2: the GPS course over ground in the heading filter (fusion.attitude._course_update).

The course is the direction of travel, not the board's heading: it gives heading through the
mount yaw (board heading less course), learnt where the field is trusted, assumed 0 (board X
along travel) without any field. Checked on the simulator's hilly road (5 Hz, its GPS course
from the velocity with 0.05 m/s noise and 0.1-0.3 s latency) and on a synthetic board.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import simulator
import simulator.scenarios as scenarios
from fusion.acceleration import flying_at
from fusion.attitude import (
    F_COURSE_USED,
    F_MAG_DISTURBED,
    F_MAG_USED,
    FilterParams,
    filter_step,
    new_state,
)
from fusion.conversion import samples_from_segment
from fusion.estimation import _filter_inputs, forward_estimate
from fusion.heading import course_rows
from fusion.pipeline import _airspeed, fuse, magnetic_reference, motion_speed
from fusion.stream import StreamingFusion
from simulator.events import MagDisturbance

GOAL_HEADING_RMSE_DEG = 2.0  # issue 13
SCALE = 0.2  # the hilly road's duration scale: 7 minutes of driving (two stops, an outage) at 5 Hz


def _wrapped(d):
    return (np.asarray(d) + 180.0) % 360.0 - 180.0


def _drive(monkeypatch, mount_yaw_deg: float = 0.0, disturbance_s: float = 0.0):
    """The hilly road's longest segment, the board at a mount yaw on the car and the field
    disturbed for disturbance_s from 20 % of the drive on; (segment, true heading deg per record)."""
    car = replace(scenarios.ROAD_CAR, mount_yaw_deg=mount_yaw_deg)
    monkeypatch.setattr(scenarios, "ROAD_CAR", car)
    if disturbance_s > 0.0:
        road = scenarios.BUILDERS["hilly-road"]

        def disturbed(seed, scale):
            spec = road(seed, scale)
            tr = spec.trajectory
            t0 = tr.t_knots[0] + 0.2 * (tr.t_knots[-1] - tr.t_knots[0])
            tr.mag_disturbances.append(MagDisturbance(t0, t0 + disturbance_s, (18.0, -12.0, 15.0), name="steel deck"))
            return spec

        monkeypatch.setitem(scenarios.BUILDERS, "hilly-road", disturbed)
    sim = simulator.simulate("hilly-road", seed=1, duration_scale=SCALE)
    seg = max(sim.segments, key=lambda s: s.n_records)
    ticks = np.asarray(sim.truth["tick"])
    idx = np.clip(np.searchsorted(ticks, seg.sensors["tick"]), 0, len(ticks) - 1)
    return seg, np.asarray(sim.truth["heading_deg"])[idx]


def _speed_and_ground(samples):
    """What fuse(smooth=False) gives the filter besides the sensors: the speed along X at the fixes
    and whether it is over the ground (not flying)."""
    air = _airspeed(samples, samples.t_s, samples.gyro_rps, samples.acc_mps2)
    return motion_speed(samples, samples.t_s, air), ~flying_at(samples.t_s, air)


def _forward_state(samples, params: FilterParams):
    """The forward filter over the samples as fuse(smooth=False) feeds it; (estimate, last state)."""
    n = len(samples)
    speed, ground = _speed_and_ground(samples)
    mref = magnetic_reference(samples)[0] if samples.mag_ut is not None else None
    course = course_rows(samples.gps_course_deg, samples.gps_speed_mps, samples.lat_deg, samples.lon_deg, n)
    inputs = _filter_inputs(
        samples.t_s,
        samples.gyro_rps,
        samples.acc_mps2,
        samples.mag_ut,
        speed,
        mref,
        ground,
        course,
    )
    state = new_state()
    est = forward_estimate(*inputs, params.record(), state, np.nan)
    return est, state[0][0]


def _first_course(samples) -> int:
    fast = np.isfinite(samples.lat_deg) & (samples.gps_speed_mps >= FilterParams().course_min_speed_mps)
    return int(np.flatnonzero(fast)[0])


def test_a_drive_without_magnetometer_has_its_heading_from_the_course(monkeypatch, road_calibration):
    """Without a field there was no heading at all; from the first fast fix on it is the course's
    (board X along travel), within the goal, batch and live."""
    seg, truth = _drive(monkeypatch)
    s = replace(samples_from_segment(seg, road_calibration), mag_ut=None)
    k0 = _first_course(s)
    params = FilterParams.for_board(seg.rate_hz)
    for smooth in (True, False):
        out = fuse(s, smooth=smooth, params=params)
        h = out["heading_deg"]
        assert np.all(np.isnan(h[:k0]))  # before it has moved fast enough: withheld
        after = slice(k0 + int(10 * seg.rate_hz), None)  # the first 10 s after: the filter settles
        shown = np.isfinite(h[after])
        assert shown.mean() > 0.95, smooth
        d = _wrapped(h[after] - truth[after])[shown]
        rmse = float(np.sqrt(np.mean(d**2)))
        assert rmse <= GOAL_HEADING_RMSE_DEG, (smooth, rmse)
        assert np.all(np.isfinite(out["heading_std_deg"][after][shown]))


def test_the_mount_yaw_of_a_box_at_90_deg_is_learnt(monkeypatch, road_calibration):
    """The board turned 90 deg on the car: the course is 90 deg off its heading. With the field
    trusted the filter learns that within 1 deg, and the course does not pull the heading off the
    field's: it is no worse than without the course. (Not within the 2 deg goal either way: the
    GPS compensation takes the speed along board X, 90 deg off here, so the tilt and with it the
    heading suffer: 2.9 deg RMS without the course, 2.5 with it; docs/benchmarks/fusion.md.)"""
    seg, truth = _drive(monkeypatch, mount_yaw_deg=90.0)
    s = samples_from_segment(seg, road_calibration)
    params = FilterParams.for_board(seg.rate_hz)
    est, st = _forward_state(s, params)
    assert (est.flags & F_COURSE_USED).any() and st.mount_yaw_set == 1.0
    assert abs(math.degrees(st.mount_yaw_rad) - 90.0) <= 1.0, math.degrees(st.mount_yaw_rad)
    assert math.degrees(math.sqrt(st.mount_yaw_var)) < 1.0
    late = slice(int(10 * seg.rate_hz), None)
    rmse = {}
    for use in (1.0, 0.0):
        h = fuse(s, smooth=False, params=replace(params, use_course=use))["heading_deg"]
        rmse[use] = float(np.sqrt(np.nanmean(_wrapped(h[late] - truth[late]) ** 2)))
    assert rmse[1.0] <= rmse[0.0], rmse


def test_a_field_disturbed_for_minutes_at_speed_keeps_the_heading(monkeypatch, road_calibration):
    """Four minutes of a disturbed field while driving: the course, through the mount yaw learnt
    before, holds the heading within the goal and its spread small; without it, the heading's
    spread grows all the disturbance long (the gyros alone)."""
    seg, truth = _drive(monkeypatch, mount_yaw_deg=30.0, disturbance_s=240.0)
    s = samples_from_segment(seg, road_calibration)
    params = FilterParams.for_board(seg.rate_hz)
    est, _ = _forward_state(s, params)
    disturbed = (est.flags & F_MAG_DISTURBED) != 0
    assert disturbed.sum() > 200 * seg.rate_hz  # the disturbance is seen, most of its length
    assert (est.flags[disturbed] & F_COURSE_USED).any()
    gyro_only, _ = _forward_state(s, replace(params, use_course=0.0))
    last = int(np.flatnonzero(disturbed)[-1])
    std_with = math.degrees(math.sqrt(est.heading_var_rad2[last]))
    std_without = math.degrees(math.sqrt(gyro_only.heading_var_rad2[last]))
    assert std_with < 0.5 * std_without, (std_with, std_without)
    for smooth in (True, False):
        h = fuse(s, smooth=smooth, params=params)["heading_deg"]
        d = _wrapped(h[disturbed] - truth[disturbed])
        rmse = float(np.sqrt(np.nanmean(d**2)))
        assert rmse <= GOAL_HEADING_RMSE_DEG, (smooth, rmse)


def _level_board_step(course, speed_is_ground: float, steps: int = 50):
    """A level board standing in a steady field for `steps` samples at 10 Hz, the last with the
    given course input: the last step's flags and the heading, mount yaw state after it."""
    st, P, work = new_state()
    prm = FilterParams().record()
    w, y, mag = np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([20.0, 0.0, -45.0])
    none = np.full(2, np.nan)
    flags = 0
    for k in range(steps):
        c = np.asarray(course, dtype=np.float64) if k == steps - 1 else none
        flags = filter_step(
            st, P, w, y, mag, math.nan, speed_is_ground, c, np.array([np.nan, np.nan, 0.0]), 0.1, prm, work
        )
    s = st[0]
    return flags, (s.n.copy(), s.heading_var, s.mount_yaw_set, s.mount_yaw_rad)


@pytest.mark.parametrize(
    "course,ground,why",
    [
        ((0.5, 12.0), 0.0, "flying: an aircraft crabs by the wind correction angle"),
        ((0.5, 2.0), 1.0, "slow: the course is noise"),
        ((math.nan, math.nan), 1.0, "no fix"),
    ],
)
def test_no_course_update_when_flying_slow_or_without_a_fix(course, ground, why):
    flags, after = _level_board_step(course, ground)
    _, reference = _level_board_step((math.nan, math.nan), 1.0)
    assert flags & F_MAG_USED  # the field was used: only the course was refused
    assert not flags & F_COURSE_USED, why
    assert np.array_equal(after[0], reference[0]) and after[1:] == reference[1:], why


def test_a_fast_fix_on_the_ground_is_used():
    """The positive case of the three above: the same board, on the ground at 12 m/s."""
    flags, (_, _, mount_set, mount_rad) = _level_board_step((0.5, 12.0), 1.0)
    assert flags & F_COURSE_USED
    assert mount_set == 1.0
    assert abs(_wrapped(math.degrees(-0.5 - mount_rad))) < 1.0  # heading 0 here: m = -course, all of it


def test_a_course_without_a_position_is_no_input():
    """A receiver's course is valid only with a fix (NMEA status A): rows without one stay NaN."""
    n = 4
    lat = np.array([np.nan, 38.0, 38.0, np.nan])
    rows = course_rows(np.array([10.0, 20.0, np.nan, 40.0]), np.array([5.0, 6.0, 7.0, 8.0]), lat, lat, n)
    assert np.isnan(rows[[0, 2, 3]]).all()
    np.testing.assert_allclose(rows[1], [math.radians(20.0), 6.0])
    assert course_rows(None, None, None, None, n) is None


def test_live_equals_the_forward_pass_with_the_course(monkeypatch, road_calibration):
    """StreamingFusion sample by sample, given what fuse(smooth=False) gives the filter (speed
    along X, ground, the course at the fixes), has its heading to 1e-9 deg (the same compiled step;
    the degrees from numpy or math), on a drive without
    a magnetometer (the heading is the course's) and one with a box at 90 deg."""
    for mount, drop_mag in ((0.0, True), (90.0, False)):
        seg, _ = _drive(monkeypatch, mount_yaw_deg=mount)
        s = samples_from_segment(seg, road_calibration)
        if drop_mag:
            s = replace(s, mag_ut=None)
        params = FilterParams.for_board(seg.rate_hz)
        batch = fuse(s, smooth=False, params=params)
        ref, info = magnetic_reference(s) if s.mag_ut is not None else (np.array([np.nan, np.nan, 0.0]), {})
        live = StreamingFusion(
            params,
            declination_deg=math.degrees(ref[2]),
            field_norm_ut=float(ref[0]),
            field_dip_deg=math.degrees(ref[1]),
        )
        speed, ground = _speed_and_ground(s)
        course = course_rows(s.gps_course_deg, s.gps_speed_mps, s.lat_deg, s.lon_deg, len(s))
        used = 0
        heading = np.empty(len(s))
        for k in range(len(s)):
            row = live.update(
                s.t_s[k],
                s.gyro_rps[k],
                s.acc_mps2[k],
                None if s.mag_ut is None else s.mag_ut[k],
                speed[k],
                bool(ground[k]),
                math.degrees(course[k, 0]),
                course[k, 1],
            )
            used += bool(row["flags"] & F_COURSE_USED)
            heading[k] = row["heading_deg"]
        assert used > 100
        hidden = np.isnan(batch["heading_deg"])
        if drop_mag:
            assert np.array_equal(hidden, np.isnan(heading))
        np.testing.assert_allclose(heading[~hidden], batch["heading_deg"][~hidden], rtol=0, atol=1e-9)


def test_without_gps_the_mount_yaw_never_enters(monkeypatch):
    """BROAD has no GPS: no course reaches the filter, so the heading's covariance with the mount
    yaw stays 0 and the field's update is the one before the course was added, term for term
    (benchmarks/accuracy.py's BROAD rows are unchanged to the last digit: docs/benchmarks/fusion.md)."""
    from attitude_motion import tumbling

    s, _ = tumbling(duration_s=30.0, noise=1.0)
    est, st = _forward_state(replace(s, lat_deg=None, lon_deg=None, gps_course_deg=None), FilterParams())
    assert (est.flags & F_MAG_USED).any()
    assert not (est.flags & F_COURSE_USED).any()
    assert st.heading_mount_cov == 0.0 and st.mount_yaw_set == 0.0 and st.mount_yaw_rad == 0.0
