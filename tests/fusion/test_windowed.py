"""The smoothed path over overlapping windows (fusion.windowed, `mrec fuse --csv`): with a lag
longer than the file it is the whole-file run to rounding (the forward passes go on from window
to window exactly), and with a short lag it stays within a measured distance of it."""

from __future__ import annotations

import csv
import subprocess
import sys
import tracemalloc

import numpy as np
from attitude_motion import circling_car
from test_chunked import ROOT, _chunks, _with_gps_and_air, write_level_board_csv

from fusion import airdata
from fusion.csv_io import CHUNK_ROWS, read_samples_csv
from fusion.pipeline import fuse
from fusion.samples import Samples, slice_samples
from fusion.windowed import FLIGHT_LAG_S, LAG_S, TOLERANCE, fuse_in_windows, learn_dp_zero_in_chunks

COLUMNS = ("roll_deg", "pitch_deg", "heading_deg", "alt_m", "airspeed_mps", "east_m", "north_m", "speed_mps")
ANGLES = ("roll_deg", "pitch_deg", "heading_deg")


def _car():
    s, _ = circling_car(duration_s=120.0, rate_hz=50.0)
    return _with_gps_and_air(s)


def _windowed(s, rows: int, lag_s: float) -> dict[str, np.ndarray]:
    parts = list(fuse_in_windows(_chunks(s, rows), lag_s=lag_s, lead_s=lag_s))
    assert [len(p["t_s"]) for p in parts] == [len(c) for c in _chunks(s, rows)]
    return {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}


def _largest_difference(whole, windowed, c) -> float:
    a, b = whole[c], windowed[c]
    assert np.array_equal(np.isfinite(a), np.isfinite(b)), c  # the same rows have a value
    d = a[np.isfinite(a)] - b[np.isfinite(a)]
    if c in ANGLES:
        d = (d + 180.0) % 360.0 - 180.0
    return float(np.max(np.abs(d)))


def test_a_lag_longer_than_the_file_is_the_whole_file_run():
    s = _car()
    whole = fuse(s, smooth=True)
    windowed = _windowed(s, 997, lag_s=1e4)
    np.testing.assert_array_equal(windowed["t_s"], s.t_s)
    for c in (*COLUMNS, "roll_std_deg", "pitch_std_deg", "heading_std_deg", "course_deg", "distance_m"):
        np.testing.assert_allclose(windowed[c], whole[c], rtol=0, atol=1e-9, equal_nan=True, err_msg=c)


def test_a_short_lag_stays_near_the_whole_file_run():
    """Chunks of 10 s with 20 s of lag on a 2-minute drive: every row near the whole file's
    (measured 0.0002 deg roll, 0.0003 pitch, 0.07 heading; at 10 s 0.005, 0.004, 0.5; at 30 s
    0.00005, 0.0001, 0.01). The air data and track have their 300 s context: the whole file."""
    s = _car()
    whole = fuse(s, smooth=True)
    windowed = _windowed(s, 500, lag_s=20.0)
    limits = {"roll_deg": 0.005, "pitch_deg": 0.005, "heading_deg": 0.3}
    limits |= {c: 1e-9 for c in ("alt_m", "airspeed_mps", "east_m", "north_m", "speed_mps")}
    got = {c: _largest_difference(whole, windowed, c) for c in COLUMNS}
    assert all(got[c] <= limits[c] for c in COLUMNS), got
    assert got["heading_deg"] > 0.0  # the lag does cut something: the test would see a difference


def _fuse_csv(src, out) -> subprocess.CompletedProcess:
    """`mrec fuse --csv SRC --out OUT` (smoothed) in a child; it must succeed."""
    res = subprocess.run(
        [sys.executable, "-c", "from backend.cli import main; main()", "fuse", "--csv", str(src), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=1800,  # a guard against a hang only
    )
    assert res.returncode == 0, res.stderr
    return res


def test_the_cli_smooths_a_file_of_several_chunks_in_windows(tmp_path):
    """`mrec fuse --csv` (smoothed, the default) on two chunks of rows: every row written, within
    the stated tolerance of the whole-file run, and the message says how it was fused."""
    src, out = tmp_path / "samples.csv", tmp_path / "result.csv"
    write_level_board_csv(src, CHUNK_ROWS + 4_000)
    res = _fuse_csv(src, out)
    assert f"smoothed with a {LAG_S:g} s lag" in res.stdout
    whole = fuse(read_samples_csv(src), smooth=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == CHUNK_ROWS + 4_000
    for c, limit in TOLERANCE.items():
        if c not in rows[0]:
            continue  # airspeed: no pitot on this board (the next test has one)
        got = np.array([float(r[c]) if r[c] else np.nan for r in rows])
        ok = np.isfinite(whole[c])
        assert np.array_equal(np.isfinite(got), ok), c
        d = (got[ok] - whole[c][ok] + 180.0) % 360.0 - 180.0
        assert np.max(np.abs(d)) <= limit + 1e-6, c  # + the CSV's 9 significant digits
    alt = np.array([float(r["alt_m"]) for r in rows])
    # the QNH median is centred over 600 s on a grid from the window's first fix: not quite local
    np.testing.assert_allclose(alt, whole["alt_m"], rtol=0, atol=0.1)


def _pitot_board(rate_hz: float = 10.0, every_s: float = 60.0, duration_s: float = 720.0) -> Samples:
    """A board with a pitot that stops for 20 s every `every_s` (by default each minute: 7,200
    rows): the dp zero drifts from 2 to 9 Pa over the file, the stop at 5 min stands in a gusty
    wind (not a zero), and the flights between stops turn and read 0.5 rho v^2 of 15-25 m/s on
    top of the zero."""
    rng = np.random.default_rng(11)
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    n = t.size
    still = (t % every_s) < 20.0
    windy = (t >= 5 * 60.0) & (t < 5 * 60.0 + 20.0)
    turn_rps = np.where(still, 0.0, 0.3 * np.sin(2 * np.pi * t / 13.0))
    gyro = rng.normal(0, 0.002, (n, 3))
    gyro[:, 2] += turn_rps
    acc = rng.normal(0, 0.02, (n, 3)) + np.array([0.0, 0.0, 9.80665])
    acc[:, 1] += np.where(still, 0.0, 20.0 * turn_rps)  # the turn's centripetal force
    speed_mps = np.where(still, 0.0, 20.0 + 5.0 * np.sin(2 * np.pi * t / 37.0))
    zero_pa = 2.0 + 7.0 * t / t[-1]
    dp = zero_pa + 0.5 * 1.2 * speed_mps**2 + rng.normal(0, 0.3, n)
    dp[windy] += 0.5 * 1.2 * (5.0 + rng.normal(0, 1.0, windy.sum())) ** 2
    fix = np.arange(n) % int(rate_hz) == 0
    return Samples(
        t_s=t,
        gyro_rps=gyro,
        acc_mps2=acc,
        pressure_pa=100_800.0 + rng.normal(0, 3.0, n),
        diff_pressure_pa=dp,
        temp_c=np.full(n, 15.0),
        gps_speed_mps=np.where(fix, speed_mps + np.abs(rng.normal(0, 0.1, n)), np.nan),
    )


def test_the_windows_take_the_whole_files_pitot_zero():
    """A 12-minute pitot board in 25 s chunks with 20 s of lag and 30 s of context: no window sees
    the whole file's still periods, so each learns another zero (and another noise floor) alone;
    with the zero of the first pass (learn_dp_zero_in_chunks) the airspeed is the whole file's."""
    s = _pitot_board()
    whole = fuse(s, smooth=True)
    learned = airdata.airspeed(
        s.diff_pressure_pa, s.pressure_pa, t_s=s.t_s, gyro_rps=s.gyro_rps, acc_mps2=s.acc_mps2,
        temp_c=s.temp_c, gps_speed_mps=s.gps_speed_mps,
    )  # fmt: skip
    zero = learn_dp_zero_in_chunks(_chunks(s, 250))
    assert (
        learned.zero_source == "still" and zero.still_periods == learned.still_periods == 11
    )  # the windy stop left out
    assert zero.noise_pa == learned.noise_pa
    np.testing.assert_array_equal(zero.at(s.t_s), learned.zero_offset_pa)

    def windowed(dp_zero):
        parts = fuse_in_windows(_chunks(s, 250), lag_s=20.0, lead_s=20.0, context_s=30.0, dp_zero=dp_zero)
        return np.concatenate([p["airspeed_mps"] for p in parts])

    given = windowed(zero)
    assert np.array_equal(np.isfinite(given), np.isfinite(whole["airspeed_mps"]))
    np.testing.assert_allclose(given, whole["airspeed_mps"], rtol=0, atol=1e-6)
    alone = windowed(None)  # what the windows did before: the test can tell the two apart
    assert np.nanmax(np.abs(alone - whole["airspeed_mps"])) > 0.1


def test_a_file_without_a_pitot_has_no_zero_to_learn():
    s = _pitot_board()
    s.diff_pressure_pa = None
    assert learn_dp_zero_in_chunks(_chunks(s, 250)) is None
    s = _pitot_board()
    s.pressure_pa = np.full(len(s), np.nan)  # no static pressure: no airspeed
    assert learn_dp_zero_in_chunks(_chunks(s, 250)) is None


def test_a_given_zero_leaves_the_default_call_alone():
    """airspeed with the zero learn_dp_zero gives is the default call, bit for bit."""
    s = _pitot_board()
    kwargs = dict(t_s=s.t_s, gyro_rps=s.gyro_rps, acc_mps2=s.acc_mps2, temp_c=s.temp_c, gps_speed_mps=s.gps_speed_mps)
    default = airdata.airspeed(s.diff_pressure_pa, s.pressure_pa, **kwargs)
    zero = airdata.learn_dp_zero(
        s.diff_pressure_pa, t_s=s.t_s, gyro_rps=s.gyro_rps, acc_mps2=s.acc_mps2, gps_speed_mps=s.gps_speed_mps
    )
    given = airdata.airspeed(s.diff_pressure_pa, s.pressure_pa, **kwargs, dp_zero=zero)
    for field in ("airspeed_mps", "dp_corrected_pa", "zero_offset_pa"):
        np.testing.assert_array_equal(getattr(given, field), getattr(default, field), err_msg=field)
    assert (given.zero_source, given.noise_pa, given.floor_mps, given.still_periods) == (
        default.zero_source, default.noise_pa, default.floor_mps, default.still_periods,
    )  # fmt: skip


def test_the_cli_gives_the_whole_files_airspeed_with_a_pitot(tmp_path):
    """`mrec fuse --csv` on a 100 Hz pitot board that stops at the start and after 1,000 s (two
    chunks of rows, each window sees one stop, the whole file interpolates between them): a first
    pass learns the whole file's zero and every row's airspeed is the whole-file run's (to the
    CSV's 9 significant digits)."""
    s = _pitot_board(rate_hz=100.0, every_s=1000.0, duration_s=1030.0)
    assert len(s) > CHUNK_ROWS
    src, out = tmp_path / "pitot.csv", tmp_path / "result.csv"
    names = ["t_s", "gyro_x_rps", "gyro_y_rps", "gyro_z_rps", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2"]
    names += ["pressure_pa", "diff_pressure_pa", "temp_c", "gps_speed_mps"]
    cols = [s.t_s, *s.gyro_rps.T, *s.acc_mps2.T, s.pressure_pa, s.diff_pressure_pa, s.temp_c, s.gps_speed_mps]
    with open(src, "w") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, np.column_stack(cols), fmt="%.17g", delimiter=",")
    res = _fuse_csv(src, out)
    assert f"smoothed with a {FLIGHT_LAG_S:g} s lag" in res.stdout  # a pitot: a flight's lag
    whole = fuse(read_samples_csv(src), smooth=True)["airspeed_mps"]
    with open(out) as f:
        got = np.array([float(r["airspeed_mps"]) if r["airspeed_mps"] else np.nan for r in csv.DictReader(f)])
    assert np.array_equal(np.isfinite(got), np.isfinite(whole))
    np.testing.assert_allclose(got, whole, rtol=1e-8, atol=TOLERANCE["airspeed_mps"])  # rtol: the CSV's digits


def test_the_first_pass_is_the_whole_files_zero_bit_for_bit():
    """learn_dp_zero_in_chunks equals airdata.learn_dp_zero over the whole arrays (centres, medians,
    noise, bit for bit), also with blocks and kept values far smaller than the file and than its
    stops (20 s at 100 Hz: 2,000 rows, each period's median found by histogram passes)."""
    for board, chunk_rows in (
        (_pitot_board(), 250),
        (_pitot_board(rate_hz=100.0, every_s=400.0, duration_s=1230.0), 4_000),
    ):
        whole = airdata.learn_dp_zero(
            board.diff_pressure_pa, t_s=board.t_s, gyro_rps=board.gyro_rps, acc_mps2=board.acc_mps2,
            gps_speed_mps=board.gps_speed_mps,
        )  # fmt: skip
        assert whole.still_periods >= 3
        for bounds in ({}, {"block_rows": 1_000, "cap": 300, "bins": 64}):
            got = learn_dp_zero_in_chunks(_chunks(board, chunk_rows), **bounds)
            np.testing.assert_array_equal(got.centres_s, whole.centres_s)
            np.testing.assert_array_equal(got.medians_pa, whole.medians_pa)
            assert got.noise_pa == whole.noise_pa and got.still_periods == whole.still_periods


def test_the_first_pass_holds_no_more_for_a_longer_file():
    """The first pass's memory does not grow with the file: the Python heap's peak (tracemalloc
    counts numpy's arrays) while learning the zero of 80,000 rows is that of 20,000 rows (it was
    72 bytes a row kept, and the still test's arrays of the file's length on top: 4.5 and 18 MB).
    Sizes only, no timing."""
    board = _pitot_board(rate_hz=10.0, duration_s=8_000.0)

    def peak_bytes(rows: int) -> int:
        part = slice_samples(board, 0, rows)
        tracemalloc.start()
        try:
            zero = learn_dp_zero_in_chunks(_chunks(part, 250), block_rows=2_000, cap=500)
            assert zero.still_periods > rows / 1_000  # a stop each minute, the windy one left out
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()

    short, long = peak_bytes(20_000), peak_bytes(80_000)
    assert long < 1.5 * short, (short, long)
    assert long < 80_000 * 72, long  # less than the columns the old first pass kept, alone
