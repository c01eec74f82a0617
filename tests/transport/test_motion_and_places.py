"""Legs and motion states on a synthetic trip of known modes; stops named from the offline gazetteer."""

import numpy as np
import pytest
from transport_testkit import G, segment

from transport import DetectionConfig, detect
from transport.places import nearest_place

RATE = 5.0


def _trip_columns(seed: int = 3):
    """5 min at rest, 10 min of truck (20 m/s, wheel vibration), 10 min of ship (8 m/s, rolling
    4 deg at 0.1 Hz, smooth), 5 min at rest: one segment at 5 Hz."""
    rng = np.random.default_rng(seed)
    spans = [("rest", 300), ("road", 600), ("ship", 600), ("rest", 300)]
    acc, gyro, roll, pitch, speed = [], [], [], [], []
    for mode, seconds in spans:
        n = int(seconds * RATE)
        t = np.arange(n) / RATE
        a = np.tile([0.0, 0.0, G], (n, 1)) + rng.normal(0, 0.004, (n, 3))
        w = rng.normal(0, 0.3, (n, 3))
        r = np.zeros(n)
        p = np.zeros(n)
        v = np.zeros(n)
        if mode == "road":
            a += rng.normal(0, 0.25, (n, 3))  # record-to-record |a| change about 0.2 m/s^2
            w += rng.normal(0, 1.5, (n, 3))
            v[:] = 20.0
        elif mode == "ship":
            r = 4.0 * np.sin(2 * np.pi * 0.1 * t)
            p = 1.5 * np.sin(2 * np.pi * 0.07 * t + 1.0)
            w[:, 0] += np.gradient(r, 1 / RATE)
            w[:, 1] += np.gradient(p, 1 / RATE)
            a += rng.normal(0, 0.02, (n, 3))
            v[:] = 8.0
        acc.append(a)
        gyro.append(w)
        roll.append(r)
        pitch.append(p)
        speed.append(v)
    return spans, np.vstack(acc), np.vstack(gyro), np.concatenate(roll), np.concatenate(pitch), np.concatenate(speed)


def _detect_trip(acc, gyro, roll, pitch, speed):
    """The trip's columns as one segment with a fix at Taiyuan on every record, detected."""
    seg = segment(
        acc.shape[0],
        acc=acc,
        gyro_dps=gyro,
        roll_deg=roll,
        pitch_deg=pitch,
        speed_mps=speed,
        utc0_ms=1.78e12,
        gps_valid=1.0,
        lat_deg=37.87,
        lon_deg=112.55,
    )
    return detect([seg], DetectionConfig(place_names=False))


def test_legs_of_rest_road_ship_rest():
    spans, acc, gyro, roll, pitch, speed = _trip_columns()
    rep = _detect_trip(acc, gyro, roll, pitch, speed)
    assert [leg.mode for leg in rep.legs] == ["rest", "road", "ship", "rest"]
    ends = np.cumsum([s for _, s in spans])
    # activity and vibration are read over +-2 s; a seaway's roll over +-30 s (its periods are
    # 3-25 s), so the ship's onset is only placed to within that window
    for leg, end, tol in zip(rep.legs[:-1], ends[:-1], (3.0, 30.0, 3.0)):
        assert leg.end_s == pytest.approx(end, abs=tol)
    road, ship = rep.legs[1], rep.legs[2]
    assert road.distance_m == pytest.approx(600 * 20.0, rel=0.03)
    assert road.mean_speed_mps == pytest.approx(20.0, rel=0.03) and road.max_speed_mps == pytest.approx(20.0, rel=0.01)
    assert ship.mean_speed_mps == pytest.approx(8.0, rel=0.06)  # its onset takes up to 30 s of the road
    assert all(0.0 < leg.confidence <= 1.0 for leg in rep.legs)
    # the two rests are stops (a minute or more), at the GPS position
    assert len(rep.stops) == 2 and rep.stops[0].duration_s == pytest.approx(300.0, abs=6.0)
    assert rep.stops[0].place.lat_deg == pytest.approx(37.87)
    assert rep.shocks == rep.drops == rep.tilts == []


def test_nearest_place_offline():
    p = nearest_place(37.87, 112.55)
    assert p.name == "Taiyuan" and p.country_code == "CN"
    assert p.distance_km == pytest.approx(0.9, abs=0.3)
    bare = nearest_place(37.87, 112.55, names=False)
    assert bare.name is None and bare.lat_deg == 37.87


def test_legs_of_a_box_upside_down():
    """Upside down the fused roll is near +-180 deg: a ship's 4 deg of rolling and the road's
    noise jump between +180 and -180 deg. A seaway's rolling is the attitude's slow swing, not
    those jumps: the legs are the same as upright."""
    _, acc, gyro, roll, pitch, speed = _trip_columns()
    rng = np.random.default_rng(5)
    roll_upside_down = (roll + 180.0 + rng.normal(0.0, 0.2, roll.size) + 180.0) % 360.0 - 180.0
    acc = acc * np.array([1.0, 1.0, -1.0])  # the accelerometer reads -g on Z
    rep = _detect_trip(acc, gyro, roll_upside_down, pitch, speed)
    assert [leg.mode for leg in rep.legs] == ["rest", "road", "ship", "rest"]
