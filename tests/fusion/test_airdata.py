"""Barometric altitude (ISA, QNH, GPS reference) and airspeed (compressible, learned zero)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fusion import airdata
from ingest import hardware


def test_isa_known_points():
    # ISA table: 1000 m -> 89874.6 Pa, 5000 m -> 54019.9 Pa, 11000 m -> 22632 Pa
    np.testing.assert_allclose(
        airdata.pressure_altitude_m([101325.0, 89874.6, 54019.9, 22632.1]), [0, 1000, 5000, 11000], atol=0.5
    )


@given(st.floats(-400, 9000), st.floats(95_000, 105_000))
def test_altitude_and_reference_are_inverse(alt, qnh):
    p = qnh * (1 - airdata.LAPSE_K_PER_M * alt / airdata.T0_K) ** airdata._EXP
    assert airdata.pressure_altitude_m(p, qnh) == pytest.approx(alt, abs=1e-6)
    assert airdata.sea_level_pressure_pa(p, alt) == pytest.approx(qnh, rel=1e-12)


def test_through_the_mpxa4115_transfer_function():
    p_true = 95_000.0
    adc = hardware.pa_to_baro_adc(p_true)
    alt = airdata.altitude(hardware.baro_adc_to_pa(adc), qnh_pa=101_325.0).alt_m
    # one ADC count is 5.1 V / 65536 / (0.009 * 5.1 V/kPa) = 1.7 Pa, about 0.15 m here
    assert alt == pytest.approx(airdata.pressure_altitude_m(p_true), abs=0.2)


def test_qnh_reference():
    p = np.array([100_000.0, 99_000.0])
    out = airdata.altitude(p, qnh_pa=102_000.0)
    assert out.reference == "qnh"
    np.testing.assert_allclose(out.alt_m, airdata.pressure_altitude_m(p, 102_000.0))
    with pytest.raises(ValueError, match="not a sea-level pressure"):
        airdata.altitude(p, qnh_pa=1013.25)  # hPa given as Pa


def test_gps_reference_follows_the_weather_and_ignores_noise():
    rng = np.random.default_rng(0)
    t = np.arange(0, 3600.0, 0.2)
    true_alt = 300 + 50 * np.sin(t / 400)
    qnh = 101_000 + 300 * t / 3600  # the weather: +3 hPa in an hour, ~25 m of apparent climb
    p = qnh * (1 - airdata.LAPSE_K_PER_M * true_alt / airdata.T0_K) ** airdata._EXP
    gps = np.full(t.size, np.nan)
    fixes = np.arange(0, t.size, 5)
    gps[fixes] = true_alt[fixes] + rng.normal(0, 5.0, fixes.size)
    out = airdata.altitude(p, t_s=t, gps_alt_m=gps, gps_window_s=600)
    assert out.reference == "gps" and out.n_fixes == fixes.size
    err = out.alt_m - true_alt
    assert np.abs(err[(t > 300) & (t < 3300)]).max() < 2.0  # GPS noise 5 m averaged away
    const = airdata.altitude(p, t_s=t, gps_alt_m=gps, gps_window_s=1e9)
    assert np.abs(const.alt_m - true_alt).max() > 10  # a constant reference misses the weather


def test_without_reference_it_is_pressure_altitude():
    out = airdata.altitude(np.array([90_000.0]), gps_alt_m=np.array([np.nan]))
    assert out.reference == "standard"


def test_compressible_airspeed_against_the_textbook():
    rho0 = airdata.air_density_kgpm3(101_325.0, 15.0)
    assert rho0 == pytest.approx(1.225, abs=1e-3)
    for v in (10.0, 30.0, 60.0):
        dp_incomp = 0.5 * rho0 * v * v
        v_c = airdata.true_airspeed_mps(dp_incomp, 101_325.0, 15.0)
        # the compressible form reads slightly lower than incompressible for the same dp
        assert v * (1 - 0.01) < v_c < v
    # exact isentropic relation for M = 0.15 at sea level
    a = np.sqrt(1.4 * airdata.R_DRY * 288.15)
    M = 0.15
    dp = 101_325.0 * ((1 + 0.2 * M * M) ** 3.5 - 1)
    assert airdata.true_airspeed_mps(dp, 101_325.0, 15.0) == pytest.approx(M * a, rel=1e-9)


def _still_then_moving(rng, n_still=200, n_move=300, rate=5.0):
    n = 2 * n_still + n_move
    t = np.arange(n) / rate
    gyro = rng.normal(0, np.radians(0.1), (n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    mv = slice(n_still, n_still + n_move)
    gyro[mv] += np.radians(20) * np.sin(np.arange(n_move) / 3.0)[:, None]
    acc[mv] += 2.0 * np.cos(np.arange(n_move) / 2.0)[:, None]
    return t, gyro, acc, mv


def test_zero_learned_while_still_and_drift_between_stops():
    rng = np.random.default_rng(1)
    t, gyro, acc, mv = _still_then_moving(rng)
    p = np.full(t.size, 100_000.0)
    zero = 20.0 + 10.0 * t / t[-1]  # the SM5651 zero drifts by 10 Pa
    v_true = np.zeros(t.size)
    v_true[mv] = 25.0
    dp_true = 100_000.0 * ((1 + v_true**2 / (7 * airdata.R_DRY * 293.15)) ** 3.5 - 1)
    dp = dp_true + zero + rng.normal(0, 1.0, t.size)
    out = airdata.airspeed(dp, p, t_s=t, gyro_rps=gyro, acc_mps2=acc, temp_c=np.full(t.size, 20.0))
    assert out.zero_source == "still" and out.still_periods == 2
    assert out.noise_pa == pytest.approx(1.0, rel=0.3)
    np.testing.assert_allclose(out.airspeed_mps[mv], 25.0, atol=0.15)
    still = np.ones(t.size, bool)
    still[mv] = False
    assert np.mean(out.airspeed_mps[still] == 0.0) > 0.98  # noise under the floor reads 0, not 3 m/s
    assert 1.0 < out.floor_mps < 4.0


def test_negative_and_missing_dp():
    t = np.arange(5) / 5.0
    out = airdata.airspeed(np.array([-50.0, 0.0, np.nan, 100.0, 5.0]), np.full(5, 101_325.0), t_s=t, zero_offset_pa=0.0)
    assert out.airspeed_mps[0] == 0.0 and out.airspeed_mps[1] == 0.0
    assert np.isnan(out.airspeed_mps[2])
    assert out.airspeed_mps[3] == pytest.approx(
        np.sqrt(2 * 100 / airdata.air_density_kgpm3(101_325.0, airdata.isa_temperature_c(0.0))), rel=2e-3
    )


def test_a_steady_cruise_is_not_taken_for_standing_still():
    rng = np.random.default_rng(2)
    n = 600
    t = np.arange(n) / 5.0
    gyro = rng.normal(0, np.radians(0.1), (n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + rng.normal(0, 0.01, (n, 3))
    dp = np.full(n, 400.0)  # 25 m/s all along, IMU perfectly quiet
    gps = np.full(n, np.nan)
    gps[::5] = 25.0
    out = airdata.airspeed(dp, np.full(n, 101_325.0), t_s=t, gyro_rps=gyro, acc_mps2=acc, gps_speed_mps=gps)
    assert out.zero_source == "none"
    assert np.nanmin(out.airspeed_mps) > 24.0


def test_a_gusty_wind_on_the_parked_pitot_is_not_taken_for_the_zero():
    rng = np.random.default_rng(3)
    t, gyro, acc, mv = _still_then_moving(rng)
    n = t.size
    dp = 30.0 + rng.normal(0, 0.5, n)  # the sensor's zero: 30 Pa
    second_stop = np.arange(n) >= mv.stop
    dp[second_stop] += 15.0 + 5.0 * np.abs(rng.normal(0, 1, second_stop.sum()))  # parked facing a gusty 5 m/s
    v_true = 25.0
    dp[mv] += 0.5 * 1.19 * v_true**2
    out = airdata.airspeed(dp, np.full(n, 100_000.0), t_s=t, gyro_rps=gyro, acc_mps2=acc, temp_c=np.full(n, 20.0))
    assert out.still_periods == 1
    np.testing.assert_allclose(out.zero_offset_pa, 30.0, atol=0.2)
    assert np.nanmedian(out.airspeed_mps[second_stop]) > 4.0  # the wind is there to see, not zeroed


def test_causal_airspeed_learns_the_zero_at_rest_and_applies_the_batch_relation():
    rng = np.random.default_rng(4)
    live = airdata.CausalAirspeed()
    p, temp = 100_000.0, 20.0
    # at rest: dp is the zero (30 Pa) plus noise; once ten readings give a zero, it reads 0
    rest = [live.update(30.0 + rng.normal(0, 1.0), p, temp, at_rest=True) for _ in range(500)]
    assert all(v > 5.0 for v in rest[:9])  # no zero yet: 30 Pa read as 7 m/s
    assert np.mean(np.array(rest[10:]) == 0.0) > 0.98  # noise under the 3-sigma floor reads 0
    assert live.zero_pa == pytest.approx(30.0, abs=0.3) and live.floor_pa == pytest.approx(3.0, rel=0.3)
    # moving: the zero stays, the airspeed is the compressible relation of the corrected dp
    zero = live.zero_pa
    v = live.update(430.0, p, temp, at_rest=False)
    assert v == pytest.approx(float(airdata.true_airspeed_mps(430.0 - zero, p, temp)), rel=1e-12)
    assert 25.0 < v < 27.0
    # quiet IMU but GPS says 25 m/s: a steady cruise, not a rest
    for _ in range(200):
        live.update(430.0, p, temp, at_rest=True, gps_speed_mps=25.0)
    assert live.zero_pa == zero
    # no temperature: the ISA temperature at the pressure altitude, as the batch
    isa = float(airdata.isa_temperature_c(airdata.pressure_altitude_m(p)))
    assert live.update(430.0, p, np.nan, at_rest=False) == pytest.approx(
        float(airdata.true_airspeed_mps(430.0 - zero, p, isa)), rel=1e-12
    )
    assert np.isnan(live.update(np.nan, p, temp, at_rest=False))


def test_causal_altitude_follows_the_fixes_median():
    live = airdata.CausalAltitude(fixes=5)
    assert live.altitude_m(101_325.0) == pytest.approx(0.0, abs=1e-9)  # standard before any fix
    p_site = 95_000.0
    qnh = float(airdata.sea_level_pressure_pa(p_site, 520.0))
    for alt in (520.0, 520.0, 900.0, 520.0, 520.0):  # one bad fix altitude is outvoted
        live.on_fix(p_site, alt)
    assert live.p_ref_pa == pytest.approx(qnh)
    assert live.altitude_m(p_site) == pytest.approx(520.0, abs=1e-6)
    live.on_fix(np.nan, 520.0)  # a fix without pressure changes nothing
    assert live.p_ref_pa == pytest.approx(qnh) and np.isnan(live.altitude_m(np.nan))


def test_the_one_sample_airspeed_equals_the_vector_formula():
    """CausalAirspeed's plain-float airspeed (the live path's, per record) against the numpy one."""
    from fusion.airdata import air_temperature_c, floored_airspeed_mps, floored_airspeed_of_one_mps

    rng = np.random.default_rng(8)
    dp = np.concatenate([rng.uniform(-50, 3000, 3000), [0.0, 2.0, 2.0000001, np.nan]])
    p = np.concatenate([rng.uniform(15_000, 115_000, 3000), [95_000.0] * 4])
    temp = np.where(rng.random(dp.shape[0]) < 0.3, np.nan, rng.uniform(-40, 60, dp.shape[0]))
    floor = 2.0
    want = floored_airspeed_mps(dp, p, air_temperature_c(temp, p), floor)
    got = np.array([floored_airspeed_of_one_mps(*v, floor) for v in zip(dp, p, temp)])
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12, equal_nan=True)
