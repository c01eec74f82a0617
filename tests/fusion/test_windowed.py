"""The smoothed path over overlapping windows (fusion.windowed, `mrec fuse --csv`): with a lag
longer than the file it is the whole-file run to rounding (the forward passes go on from window
to window exactly), and with a short lag it stays within a measured distance of it."""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
from attitude_motion import circling_car
from test_chunked import ROOT, _chunks, _with_gps_and_air, write_level_board_csv

from fusion.csv_io import CHUNK_ROWS, read_samples_csv
from fusion.pipeline import fuse
from fusion.windowed import LAG_S, TOLERANCE, fuse_in_windows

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


def test_the_cli_smooths_a_file_of_several_chunks_in_windows(tmp_path):
    """`mrec fuse --csv` (smoothed, the default) on two chunks of rows: every row written, within
    the stated tolerance of the whole-file run, and the message says how it was fused."""
    src, out = tmp_path / "samples.csv", tmp_path / "result.csv"
    write_level_board_csv(src, CHUNK_ROWS + 4_000)
    res = subprocess.run(
        [sys.executable, "-c", "from backend.cli import main; main()", "fuse", "--csv", str(src), "--out", str(out)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=1800,  # a guard against a hang only
    )
    assert res.returncode == 0, res.stderr
    assert f"smoothed with a {LAG_S:g} s lag" in res.stdout
    whole = fuse(read_samples_csv(src), smooth=True)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == CHUNK_ROWS + 4_000
    for c, limit in TOLERANCE.items():
        got = np.array([float(r[c]) if r[c] else np.nan for r in rows])
        ok = np.isfinite(whole[c])
        assert np.array_equal(np.isfinite(got), ok), c
        d = (got[ok] - whole[c][ok] + 180.0) % 360.0 - 180.0
        assert np.max(np.abs(d)) <= limit + 1e-6, c  # + the CSV's 9 significant digits
    alt = np.array([float(r["alt_m"]) for r in rows])
    # the QNH median is centred over 600 s on a grid from the window's first fix: not quite local
    np.testing.assert_allclose(alt, whole["alt_m"], rtol=0, atol=0.1)
