"""The trip clock from the board's tick tied to GPS: segments placed to milliseconds, not to the
receiver's latency.

A fix is stamped with the tick at which the board decoded it, 0.1-0.3 s after its UTC second, and
the tick's period rounds it down by up to 0.2 s more at 5 Hz. A segment's own tick-to-UTC line
(ingest Segment.tick_to_utc: the median over its fixes) is off by the median of those draws; a
trip placed segment by segment from UTC was off by their difference (10-50 ms on the simulated
trips: the 53 ms of docs/benchmarks/events.md). Where the tick ran through the idle span, one line
through every fix of the boot places the segments on the tick itself.
"""

import numpy as np
import pytest
from transport_testkit import segment

from transport.trip import build_trip

RATE_HZ = 5.0
UTC0_MS = 1_766_000_000_123.0  # the fixes' UTC seconds fall anywhere in a tick's period
LATENCY_S = (0.10, 0.30)  # from a fix's UTC second to the board decoding it (simulator/gps.py)


def _fixes(first_tick: int, n_records: int, latency_s: tuple[float, float], rng):
    """One fix per UTC second within the records, stamped with the tick that decoded it."""
    t0, t1 = first_tick / RATE_HZ, (first_tick + n_records - 1) / RATE_HZ
    epochs = np.arange(np.ceil(t0), np.floor(t1 - 0.3))
    decoded = epochs + rng.uniform(*latency_s, epochs.size)
    ticks = np.floor(decoded * RATE_HZ).astype(np.int64)
    return ticks, UTC0_MS + epochs * 1000.0


def _segment(index: int, start_tick: int, n: int, latency_s, rng, tick_of_utc=None):
    """A segment as a parsed dump gives it: its utc_ms column from its own fixes' median line."""
    ticks, utc = _fixes(start_tick if tick_of_utc is None else tick_of_utc, n, latency_s, rng)
    if tick_of_utc is not None:  # the tick paused while idle: the board's ticks lag UTC's
        ticks = ticks - (tick_of_utc - start_tick)
    offset = float(np.median(utc - (ticks - start_tick) * 1000.0 / RATE_HZ))  # utc at the segment's t_s = 0
    seg = segment(n, RATE_HZ, index=index, start_tick=start_tick, utc0_ms=offset)
    seg.gps_tick, seg.gps_utc_ms = ticks, utc
    return seg


def test_segments_are_placed_on_the_tick_clock_to_a_few_ms():
    rng = np.random.default_rng(3)
    a = _segment(0, 1000, 1500, LATENCY_S, rng)  # 5 min
    b = _segment(1, 1000 + 1500 + 9000, 1500, LATENCY_S, rng)  # 30 min later
    # each segment's own UTC line is off by the median of its fixes' latency, rounded to the tick
    own = (b.col("utc_ms")[0] - a.col("utc_ms")[0]) / 1000.0 - (b.start_tick - a.start_tick) / RATE_HZ
    assert abs(own) >= 0.02
    trip = build_trip([a, b])
    true_start_s = (b.start_tick - a.start_tick) / RATE_HZ
    assert trip.segments[1].start_s == pytest.approx(true_start_s, abs=0.01)
    (idle,) = trip.idle
    assert idle.duration_s == pytest.approx(9001 / RATE_HZ, abs=0.01)


def test_a_tick_that_paused_while_idle_places_from_utc():
    """The firmware may stop the tick while it sleeps (docs/recorder-format.md): the fixes of the
    two segments then disagree with one line by the idle time, and UTC places the segment."""
    rng = np.random.default_rng(4)
    a = _segment(0, 1000, 1500, LATENCY_S, rng)
    # an hour idle on UTC, but the tick resumed where it stopped
    b = _segment(1, 2500, 1500, LATENCY_S, rng, tick_of_utc=2500 + 18000)
    trip = build_trip([a, b])
    assert trip.segments[1].start_s == pytest.approx((18000 + 1500) / RATE_HZ, abs=0.3)
