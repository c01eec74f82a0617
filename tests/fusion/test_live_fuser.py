"""fusion.stream.LiveFuser gives, record by record, the batch filter's forward-pass numbers on the
same records (conversion and calibration included), and sensible air data and track."""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from fusion.attitude import FilterParams
from fusion.calibration import Calibration
from fusion.conversion import samples_from_segment
from fusion.pipeline import fuse
from fusion.stream import LiveFuser
from ingest import hardware as hw
from ingest.records import GPS_DTYPE, SENSOR_DTYPE, Segment, Trigger

RATE = 50.0
SERIAL = 77


def _records(n: int, rng) -> tuple[np.ndarray, dict[int, np.void]]:
    """A board rocking about all axes while moving east at 5 m/s, fixes at 1 Hz."""
    t = np.arange(n) / RATE
    rate_rps = np.stack([0.3 * np.sin(0.7 * t), 0.2 * np.cos(0.5 * t), 0.1 + 0.05 * np.sin(0.3 * t)], axis=1)
    att = [Rotation.identity()]
    for w in rate_rps[:-1]:
        att.append(att[-1] * Rotation.from_rotvec(w / RATE))
    up_body = np.array([r.inv().apply([0.0, 0.0, 1.0]) for r in att])
    north_body = np.array([r.inv().apply([0.0, 20.0, -40.0]) for r in att])  # uT, NWU-ish field
    s = np.zeros(n, SENSOR_DTYPE)
    s["tick"] = 1000 + np.arange(n)
    g = hw.rps_to_gyro_counts(rate_rps + rng.normal(0, 0.002, (n, 3)))
    a = hw.mps2_to_acc_counts(hw.G0_MPS2 * up_body + rng.normal(0, 0.02, (n, 3)))
    m = hw.ut_to_mag_counts(north_body + rng.normal(0, 0.2, (n, 3)))
    s["gyro_x"], s["gyro_y"], s["gyro_z"] = g.T
    s["acc_x"], s["acc_y"], s["acc_z"] = a.T
    s["acc_x2"] = a[:, 0]
    s["mag_x"], s["mag_y"], s["mag_z"] = m.T
    s["baro_adc"] = hw.pa_to_baro_adc(np.full(n, 95_000.0) + rng.normal(0, 5, n))
    s["diff_adc"] = hw.pa_to_diff_adc(np.full(n, 2.0) + rng.normal(0, 0.5, n))
    fixes = {}
    for k in range(0, n, int(RATE)):
        f = np.zeros((), GPS_DTYPE)
        f["tick"], f["utc_ms"], f["fix"], f["sats"] = s["tick"][k], 1_797_000_000_000 + int(t[k] * 1000), 1, 9
        f["lat_e7"] = int(48.1 * 1e7)
        f["lon_e7"] = int((11.5 + 5.0 * t[k] / (111_320 * math.cos(math.radians(48.1)))) * 1e7)
        f["alt_dm"], f["sog_cmps"], f["course_cdeg"] = 5200, 500, 9000
        fixes[k] = f
    return s, fixes


def _in_batches(fuser: LiveFuser, t, sensors, fixes, sizes) -> list[dict]:
    """The rows of `fuser.push_many` over the records in batches of the sizes, in turn."""
    rows, k, i = [], 0, 0
    while k < len(t):
        idx = list(range(k, min(len(t), k + sizes[i % len(sizes)])))
        rows += fuser.push_many(t[idx], sensors[idx], [fixes.get(j) for j in idx])
        k, i = idx[-1] + 1, i + 1
    return rows


def test_live_rows_equal_the_batch_forward_pass():
    rng = np.random.default_rng(1)
    sensors, fixes = _records(1500, rng)
    cal = Calibration.identity(SERIAL)
    fuser = LiveFuser(board_serial=SERIAL, rate_hz=RATE, calibration=cal)
    t = (sensors["tick"] - sensors["tick"][0]) / RATE
    live = [fuser.push(float(t[k]), sensors[k], fixes.get(k)) for k in range(len(sensors))]

    gps = np.array([fixes[k] for k in sorted(fixes)], dtype=GPS_DTYPE)
    seg = Segment(SERIAL, 1, 0, int(sensors["tick"][0]), RATE, Trigger.MANUAL, 0, sensors, gps)
    samples = samples_from_segment(seg, cal)
    batch = fuse(samples, smooth=False, params=FilterParams.for_board(RATE), declination_deg=fuser.declination_deg)
    for name in ("roll_deg", "pitch_deg", "roll_std_deg", "pitch_std_deg"):
        got = np.array([r[name] for r in live])
        np.testing.assert_allclose(got, batch[name], rtol=0, atol=1e-9, err_msg=name)
    for name in ("gyro_x_dps", "acc_z_mps2", "mag_y_ut", "pressure_pa"):
        np.testing.assert_allclose([r[name] for r in live], batch[name], rtol=0, atol=1e-9, err_msg=name)


def test_track_air_data_and_utc_are_causal_and_plausible():
    rng = np.random.default_rng(2)
    sensors, fixes = _records(600, rng)
    fuser = LiveFuser(board_serial=SERIAL, rate_hz=RATE)
    t = (sensors["tick"] - sensors["tick"][0]) / RATE
    rows = [fuser.push(float(t[k]), sensors[k], fixes.get(k)) for k in range(len(sensors))]
    east = np.array([r["east_m"] for r in rows])
    assert np.all(np.diff(east) >= -1e-6), "moving east at 5 m/s, extrapolated between fixes"
    assert abs(east[-1] - 5.0 * t[-1]) < 1.0
    assert all(r["gps_valid"] == 1.0 for r in rows)
    assert abs(rows[-1]["distance_m"] - 5.0 * t[550]) < 2.0  # counted fix to fix
    alt = np.array([r["alt_m"] for r in rows[60:]])
    assert np.all(np.abs(alt - 520.0) < 5.0), "barometric altitude referenced to the GPS altitude"
    utc = np.array([r["utc_ms"] for r in rows])
    np.testing.assert_allclose(np.diff(utc), 1000.0 / RATE, atol=1e-6)
    assert abs(utc[0] - 1_797_000_000_000) < 1.0


def test_out_of_order_time_is_refused():
    rng = np.random.default_rng(3)
    sensors, _ = _records(3, rng)
    fuser = LiveFuser(board_serial=SERIAL, rate_hz=RATE)
    fuser.push(0.0, sensors[0], None)
    try:
        fuser.push(0.0, sensors[1], None)
    except ValueError as exc:
        assert "not after" in str(exc)
    else:
        raise AssertionError("a repeated time must be refused")


def test_batches_of_any_size_give_the_record_by_record_rows():
    """The live worker fuses what waited in its queue as one batch: the rows must not depend on it."""
    rng = np.random.default_rng(4)
    sensors, fixes = _records(1200, rng)
    t = (sensors["tick"] - sensors["tick"][0]) / RATE
    one = LiveFuser(board_serial=SERIAL, rate_hz=RATE, start_utc_ms=1_796_999_990_000)
    single = [one.push(float(t[k]), sensors[k], fixes.get(k)) for k in range(len(t))]
    many = LiveFuser(board_serial=SERIAL, rate_hz=RATE, start_utc_ms=1_796_999_990_000)
    batched = _in_batches(many, t, sensors, fixes, (1, 7, 50, 3, 200, 13, 120))
    assert len(batched) == len(single)
    for name in [*single[0]]:
        a = np.array([r[name] for r in single], dtype=float)
        b = np.array([r[name] for r in batched], dtype=float)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, equal_nan=True, err_msg=name)
    assert one.clock() == many.clock() and one.altitude_reference == many.altitude_reference


def test_a_calibrated_board_converts_as_the_dump_path_in_any_batch():
    """The live conversion (fusion.live_kernel, compiled) against the dump's (`samples_from_segment`,
    numpy): a calibration with cross-axis terms, offsets, g-sensitivity, the redundant X channel
    and a pitot zero, record by record and in batches of 1 to 200."""
    from fusion.calibration.model import LinearCalibration, RedundantAxis

    rng = np.random.default_rng(6)
    sensors, fixes = _records(900, rng)
    off = lambda scale: np.eye(3) + rng.normal(0, scale, (3, 3))  # noqa: E731
    cal = Calibration(
        board_serial=SERIAL,
        acc=LinearCalibration(J=off(0.01), E=rng.normal(0, 0.05, 3)),
        gyro=LinearCalibration(J=off(0.01), E=rng.normal(0, 0.005, 3)),
        gyro_g_sens=rng.normal(0, 5e-4, (3, 3)),
        mag=LinearCalibration(J=off(0.02), E=rng.normal(0, 3.0, 3)),
        acc_x2=RedundantAxis(p=np.array([0.99, 0.01, 0.0]), b=0.02, weight=0.5, tolerance_mps2=0.3),
        diff_pressure_offset_pa=1.5,
    )
    t = (sensors["tick"] - sensors["tick"][0]) / RATE
    gps = np.array([fixes[k] for k in sorted(fixes)], dtype=GPS_DTYPE)
    seg = Segment(SERIAL, 1, 0, int(sensors["tick"][0]), RATE, Trigger.MANUAL, 0, sensors, gps)
    dump = samples_from_segment(seg, cal)
    one = LiveFuser(board_serial=SERIAL, rate_hz=RATE, calibration=cal)
    single = [one.push(float(t[k]), sensors[k], fixes.get(k)) for k in range(len(t))]
    many = LiveFuser(board_serial=SERIAL, rate_hz=RATE, calibration=cal)
    batched = _in_batches(many, t, sensors, fixes, (200, 1, 2, 37, 120, 5))
    columns = {
        "gyro_x_dps": np.degrees(dump.gyro_rps[:, 0]),
        "gyro_z_dps": np.degrees(dump.gyro_rps[:, 2]),
        "acc_x_mps2": dump.acc_mps2[:, 0],
        "acc_y_mps2": dump.acc_mps2[:, 1],
        "mag_z_ut": dump.mag_ut[:, 2],
        "diff_pressure_pa": dump.diff_pressure_pa,
    }
    for name, want in columns.items():
        np.testing.assert_allclose([r[name] for r in single], want, rtol=0, atol=1e-9, err_msg=name)
    for name in single[0]:
        a = np.array([r[name] for r in single], dtype=float)
        b = np.array([r[name] for r in batched], dtype=float)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, equal_nan=True, err_msg=name)
