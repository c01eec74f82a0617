"""Event bursts (format 2, ingest.bursts.Burst) as high-rate windows: measured figures from the
high-g part, "saturated" from the standard board's, damaged bursts never filled in."""

import numpy as np
import pytest
from transport_testkit import G, Logger, segment

from ingest import hardware as hw
from ingest.bursts import AccelPart, Burst, BurstReason
from ingest.records import RecordFlag
from transport import DetectionConfig, detect
from transport.sources import windows_from_burst

START_TICK = 1000
RATE = 5.0


def make_burst(lg: Logger, part: AccelPart, trigger_tick: int, pre: int, reason=BurstReason.SHOCK) -> Burst:
    """The logger's samples as a part's counts (nominal transfer function, railed at its limit)."""
    mg = hw.HIGHG_MG_PER_LSB if part == AccelPart.ADXL375 else hw.ACC_MG_PER_LSB
    limit = hw.HIGHG_COUNT_LIMIT if part == AccelPart.ADXL375 else hw.ACC_COUNT_LIMIT
    counts = np.clip(np.round(lg.acc / G * 1000.0 / mg), -limit, limit).astype(np.int16)
    if part == AccelPart.ADIS16209:
        counts = np.column_stack([counts, counts[:, 0]])  # X2, the redundant X channel
    n = counts.shape[0]
    return Burst(
        board_serial=7,
        segment_index=0,
        burst_index=0,
        trigger_tick=trigger_tick,
        trigger_offset_ms=-100.0,
        trigger_utc_ms=None,
        reason=reason,
        part=part,
        rate_hz=lg.rate_hz,
        pre_trigger_samples=pre,
        threshold_g=1.6,
        acc_counts=counts,
        acc_valid=np.ones(n, bool),
    )


def _trip_with(burst: Burst, sat_record: int):
    flags = np.zeros(600, np.uint16)
    flags[sat_record] = RecordFlag.ACC_SATURATED
    acc = np.tile([0.0, 0.0, G], (600, 1))
    acc[sat_record] = [1.7 * G, 0.0, 1.2 * G]
    seg = segment(600, acc=acc, flags=flags, start_tick=START_TICK, trigger="shock")
    seg.bursts = windows_from_burst(burst, START_TICK, RATE)
    return detect([seg], DetectionConfig(place_names=False))


def test_high_g_burst_measures_the_shock_and_replaces_the_indicative_one():
    lg = Logger(0.5, 3200.0, noise_g=0.1)  # the ADXL375 at 3200 Hz: about 2 LSB of noise
    lg.half_sine(0.2, 0.004, 30.0, direction=(0.0, 0.0, 1.0))  # struck from below
    b = make_burst(lg, AccelPart.ADXL375, START_TICK + 150, pre=int(0.2 * 3200))
    t_trigger = 150 / RATE - 0.1
    rep = _trip_with(b, 150)
    (shock,) = rep.shocks  # the 5 Hz record's indicative shock is the burst's, not a second one
    assert shock.source == "burst" and shock.quality == "measured" and not shock.lower_bound
    assert shock.peak_dynamic_g == pytest.approx(30.0, rel=0.10)
    assert shock.t_s == pytest.approx(t_trigger, abs=0.002)
    assert shock.face == "bottom (-Z)"
    assert shock.delta_v_mps == pytest.approx(2 * 30.0 * G * 0.004 / np.pi, rel=0.10)


def test_standard_board_burst_is_saturated_never_a_wrong_peak():
    lg = Logger(0.5, 1000.0)
    lg.half_sine(0.2, 0.010, 8.0, direction=(1.0, 0.0, 0.0))
    b = make_burst(lg, AccelPart.ADIS16209, START_TICK + 150, pre=200)
    rep = _trip_with(b, 150)
    (shock,) = rep.shocks
    assert shock.source == "burst" and shock.quality == "saturated" and shock.lower_bound
    assert shock.label == ">= 1.7 g (saturated)"
    assert shock.duration_ms > 0 and shock.saturated_ms > 0


def test_damaged_burst_is_split_not_filled_in():
    lg = Logger(0.5, 1000.0)
    b = make_burst(lg, AccelPart.ADXL375, START_TICK + 150, pre=200)
    b.acc_valid[240:260] = False  # a torn page's slots
    b.acc_valid[495:] = False  # a piece too short to analyse
    windows = windows_from_burst(b, START_TICK, RATE)
    assert [len(w) for w in windows] == [240, 235]
    assert windows[1].t_s[0] - windows[0].t_s[-1] == pytest.approx(0.021)
    assert all(np.isfinite(w.acc_mps2).all() for w in windows)
    assert windows[0].acc_range_mps2 == pytest.approx(200.0 * G)


def test_free_fall_burst_gives_the_drop_height():
    lg = Logger(1.5, 1000.0, noise_g=0.1)
    lg.free_fall(0.3, 0.8, impact_s=0.008)
    b = make_burst(lg, AccelPart.ADXL375, START_TICK + 150, pre=300, reason=BurstReason.FREE_FALL)
    rep = _trip_with(b, 152)
    (drop,) = rep.drops
    assert drop.source == "burst" and drop.quality == "measured"
    assert drop.height_m == pytest.approx(0.8, rel=0.10)
    assert drop.t_s == pytest.approx(150 / RATE - 0.1, abs=0.005)
    assert rep.shocks == []  # the impact is the drop's


def test_box_at_rest_upside_down_is_not_a_shock_when_its_roll_wraps():
    """Upside down the fused roll is +-180 deg, and its noise crosses from +179.8 to -179.8
    between records. The attitude between records is the up direction's, on the sphere: a line
    through the numbers would pass through roll 0 (upright), and gravity's direction would swing
    through the board, a 2 g 'shock' in a box lying still (handling-yard seed 4: a 1.99 g shock
    0.32 s after a drop that landed it upside down)."""
    lg = Logger(1.0, 200.0, noise_g=0.002)
    lg.acc[:, 2] *= -1.0  # upside down: the accelerometer reads -g on Z
    b = make_burst(lg, AccelPart.ADIS16209, START_TICK + 150, pre=100, reason=BurstReason.FREE_FALL)
    roll = np.where(np.arange(600) % 2 == 0, 179.8, -179.8)
    seg = segment(600, roll_deg=roll, start_tick=START_TICK, trigger="shock")
    seg.bursts = windows_from_burst(b, START_TICK, RATE)
    rep = detect([seg], DetectionConfig(place_names=False))
    assert rep.shocks == [] and rep.drops == []
