"""5 Hz records on a rough road: a bump that throws the box off the bed is a shock, not a fall.

The records are made as the board makes them: the mean of each 0.2 s period of 1 kHz samples the
ADIS16209 clipped at +-1.7 g, ACC_SATURATED where a sample of the period clipped. A bump pushes
the box up (clipping the vertical axis) and throws it for a flight of a few centimetres, under
one record period; its landing clips again. The flight pulls a record's mean down like a short
fall does, so before this the records read it as a 4-7 cm indicative drop (rough-road scenario,
docs/benchmarks/events.md). A handler's drop of the same records' depth starts from a box held
at 1 g, with no push before it, and stays a drop.
"""

import numpy as np
import pytest
from transport_testkit import G, Logger, at_rest_context, segment

from ingest.records import RecordFlag
from transport.indicative import detect_in_records
from transport.trip import build_trip

SAMPLE_HZ = 1000.0
RECORD_HZ = 5.0
RANGE_G = 1.7


def records(lg: Logger):
    """The board's 5 Hz records of a logger's samples: means of clipped samples, with the flag."""
    m = int(SAMPLE_HZ / RECORD_HZ)
    n = lg.t_s.size // m
    limit = RANGE_G * G
    acc = np.clip(lg.acc[: n * m], -limit, limit).reshape(n, m, 3)
    clipped = (np.abs(lg.acc[: n * m]) >= limit).any(axis=1).reshape(n, m).any(axis=1)
    flags = np.where(clipped, int(RecordFlag.ACC_SATURATED), 0)
    return segment(n, RECORD_HZ, acc=acc.mean(axis=1), flags=flags)


def trip_s(t_sample_s: float) -> float:
    """A sample's time on the trip clock: a record is stamped at the end of its period
    (transport/indicative.py) and the trip clock starts at the first record's stamp."""
    return t_sample_s - 1.0 / RECORD_HZ


def throw(lg: Logger, t0_s: float, push_s: float, push_g: float) -> tuple[float, float]:
    """A bump's throw: the bed pushes the box up (a half-sine of push_g over 1 g), the box flies
    (|a| = 0) until it lands with the speed it left with, and the landing stops it in 10 ms.
    Returns (the flight's start, the landing's time)."""
    lg.half_sine(t0_s, push_s, push_g, (0.0, 0.0, 1.0))
    v = 2.0 * push_g * G * push_s / np.pi - G * push_s  # the push's velocity change less gravity's
    flight_s = 2.0 * v / G
    t_off = t0_s + push_s
    sel = (lg.t_s >= t_off) & (lg.t_s < t_off + flight_s)
    lg.acc[sel] = 0.0
    lg.half_sine(t_off + flight_s, 0.01, v * np.pi / (2.0 * 0.01) / G, (0.0, 0.0, 1.0))
    return t_off, t_off + flight_s


def _detect(lg: Logger):
    trip = build_trip([records(lg)])
    return detect_in_records(trip.segments[0], G, at_rest_context())


@pytest.mark.parametrize("t0_s", [20.05, 20.1, 20.17])  # where the throw falls in a record's period
@pytest.mark.parametrize("push_s, push_g", [(0.05, 2.5), (0.06, 3.0), (0.04, 3.5)])
def test_a_bump_that_throws_the_box_is_a_shock_not_a_drop(t0_s, push_s, push_g):
    lg = Logger(40.0, SAMPLE_HZ)
    t_off, t_land = throw(lg, t0_s, push_s, push_g)
    assert 0.05 <= t_land - t_off <= 0.2  # a flight under one record period: a few centimetres
    shocks, drops = _detect(lg)
    assert drops == []
    (s,) = shocks  # the push and the landing: one event
    assert s.quality == "indicative" and s.lower_bound and ">= 1.7 g" in s.label
    assert trip_s(t0_s) - 0.3 <= s.t_s <= trip_s(t_land) + 0.3


@pytest.mark.parametrize("height_m", [0.2, 0.3, 0.5])
def test_a_drop_among_throws_is_still_a_drop(height_m):
    lg = Logger(60.0, SAMPLE_HZ)
    throw(lg, 10.1, 0.05, 2.5)
    t_imp = lg.free_fall(30.03, height_m)
    throw(lg, 45.12, 0.06, 3.0)
    shocks, drops = _detect(lg)
    (d,) = drops
    assert d.quality == "indicative"
    assert d.t_s == pytest.approx(trip_s(30.03), abs=0.05)
    assert d.t_impact_s == pytest.approx(trip_s(t_imp), abs=0.2)  # the impact's record is clipped
    assert len(shocks) == 2 and all(abs(s.t_s - trip_s(30.03)) > 5.0 for s in shocks)  # the two throws
