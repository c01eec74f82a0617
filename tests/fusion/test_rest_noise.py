"""The gyro's noise density learnt causally on the forward paths (fusion.stillness.RestNoise): a CSV
does not say how noisy its gyro is, and the live filter cannot read the future.

It reads a still recording's white noise back (the datasheet's figure, the whole file's function's),
never lowers the figure given, takes NaN rows, and is applied alike by every forward path: the live
engine in any batches (fusion.live_chunk through fusion.chunked), `StreamingFusion` sample by sample,
`fuse(smooth=False)` and `mrec fuse --csv --forward-only` (65,536-row chunks). A board keeps its
datasheet figure.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import replace

import numpy as np
import pytest
from test_chunked import ATTITUDE, fuse_forward_only
from test_motion_model import _write_csv

from fusion.attitude import FilterParams
from fusion.chunked import ChunkedFusion
from fusion.csv_io import iter_sample_chunks
from fusion.estimation import forward_estimate_learning
from fusion.live_chunk import LiveChunk
from fusion.pipeline import fuse
from fusion.samples import Samples
from fusion.stillness import RestNoise, gyro_noise_density_at_rest
from fusion.stream import LiveFuser, StreamingFusion

BOARD_DENSITY = math.radians(0.1)  # the ADIS16100's datasheet figure: seven times the default
GIVEN = FilterParams().gyro_noise_density  # what a CSV's filter starts from (BROAD's quiet IMU)


def _still(rate_hz: float, seconds: float, density: float, seed: int, t0: float = 0.0):
    """A sensor standing still, tilted, with a white gyro noise of `density` (rad/s/sqrt(Hz)) on a bias."""
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(int(round(seconds * rate_hz))) / rate_hz
    gyro = rng.normal(0.0, density * math.sqrt(rate_hz), (len(t), 3)) + np.radians([0.3, -0.2, 0.1])
    acc = np.array([0.8, -0.5, 9.74]) + rng.normal(0.0, 0.01, (len(t), 3))
    return t, gyro, acc


def _moving_then_still(rate_hz: float = 50.0, moving_s: float = 60.0, still_s: float = 120.0) -> Samples:
    """Turning (over 14 deg/s all along) and shaken for moving_s, then standing still with the
    board's gyro noise: nothing to learn from until moving_s, then the figure is raised."""
    rng = np.random.default_rng(11)
    t = np.arange(int(round(moving_s * rate_hz))) / rate_hz
    gyro = np.stack([0.3 * np.sin(t / 2.0), 0.2 * np.cos(t / 3.0), 0.25 + 0.0 * t], axis=1)
    gyro += rng.normal(0.0, BOARD_DENSITY * math.sqrt(rate_hz), gyro.shape)
    acc = np.array([0.0, 0.0, 9.80665]) + 0.5 * np.sin(2.0 * math.pi * 0.7 * t)[:, None] * [1.0, 0.6, 0.2]
    acc += rng.normal(0.0, 0.01, acc.shape)
    t2, gyro2, acc2 = _still(rate_hz, still_s, BOARD_DENSITY, seed=12, t0=moving_s)
    return Samples(t_s=np.concatenate([t, t2]), gyro_rps=np.vstack([gyro, gyro2]), acc_mps2=np.vstack([acc, acc2]))


@pytest.mark.parametrize("rate_hz", [5.0, 100.0])
def test_a_long_still_recording_is_read_back_as_it_comes(rate_hz):
    t, gyro, acc = _still(rate_hz, 600.0, BOARD_DENSITY, seed=3)
    rest = RestNoise(GIVEN)
    changes = rest.feed(t, gyro, acc)
    whole = gyro_noise_density_at_rest(t, gyro, acc)
    assert abs(rest.density / BOARD_DENSITY - 1.0) < 0.05, math.degrees(rest.density)
    assert abs(rest.density / whole - 1.0) < 0.02, (math.degrees(rest.density), math.degrees(whole))
    # raised once ten seconds of quiet blocks have come (the first and each block's neighbour wait)
    assert changes and 10.0 <= rest.raised_at_s <= 14.0, rest.raised_at_s
    assert changes[-1][1] == rest.density


def test_it_never_lowers_the_figure_given():
    """A gyro quieter than the default (BROAD's is 0.006): the filter keeps the figure, bit for bit."""
    t, gyro, acc = _still(50.0, 120.0, math.radians(0.005), seed=4)
    rest = RestNoise(GIVEN)
    assert rest.feed(t, gyro, acc) == [] and rest.density == GIVEN and rest.quiet_blocks > 100
    s = Samples(t_s=t, gyro_rps=gyro, acc_mps2=acc)
    learning, given = ChunkedFusion(FilterParams()), ChunkedFusion(FilterParams(gyro_noise_from_rest=False))
    a, b = learning.push(s), given.push(s)
    for c in ATTITUDE:
        assert np.array_equal(a[c], b[c], equal_nan=True), c
    assert learning.gyro_noise_density == GIVEN and learning.gyro_noise_raised_at_s is None


def test_nan_rows_and_a_time_gap_are_passed_over():
    t, gyro, acc = _still(100.0, 300.0, BOARD_DENSITY, seed=5)
    gyro[(t % 20.0) < 2.0, 1] = np.nan  # a gyro axis missing two seconds in twenty
    acc[(t > 150.0) & (t < 153.0)] = np.nan  # the accelerometer missing three seconds
    t = np.where(t > 200.0, t + 30.0, t)  # half a minute with no samples at all
    rest = RestNoise(GIVEN)
    rest.feed(t, gyro, acc)
    assert abs(rest.density / BOARD_DENSITY - 1.0) < 0.05, math.degrees(rest.density)
    empty = RestNoise(GIVEN)
    assert empty.feed(t, np.full_like(gyro, np.nan), acc) == [] and empty.density == GIVEN


@pytest.mark.parametrize("sizes", [(1,), (7, 1, 3), (250,), (100_000,)])
def test_live_equals_forward_only_with_the_figure_raised_mid_recording(sizes):
    """The live engine in batches of any size, StreamingFusion sample by sample and
    fuse(smooth=False) change the figure at the same sample, so their numbers stay the same."""
    s = _moving_then_still()
    whole = ChunkedFusion()
    want = whole.push(s)
    assert 70.0 <= whole.gyro_noise_raised_at_s <= 75.0, whole.gyro_noise_raised_at_s
    assert abs(whole.gyro_noise_density / BOARD_DENSITY - 1.0) < 0.05
    engine, got, k, i = ChunkedFusion(), [], 0, 0
    while k < len(s):
        n = sizes[i % len(sizes)]
        got.append(engine.push(Samples(**_rows(s, k, k + n))))
        k, i = k + n, i + 1
    for c in ATTITUDE:
        a = np.concatenate([g[c] for g in got])
        np.testing.assert_allclose(a, want[c], rtol=0, atol=1e-12, equal_nan=True, err_msg=c)
    assert engine.gyro_noise_density == whole.gyro_noise_density
    # and the figure mattered: the same engine with the figure as given parts from it at the raise
    given = ChunkedFusion(FilterParams(gyro_noise_from_rest=False)).push(s)
    before = s.t_s <= whole.gyro_noise_raised_at_s
    assert np.array_equal(given["pitch_std_deg"][before], want["pitch_std_deg"][before])
    assert np.max(np.abs(given["pitch_std_deg"][~before] - want["pitch_std_deg"][~before])) > 1e-3


def _rows(s: Samples, a: int, b: int) -> dict:
    return {f: (None if getattr(s, f) is None else getattr(s, f)[a:b]) for f in s.__dataclass_fields__}


def test_streaming_fusion_and_the_whole_files_forward_pass_learn_it_alike():
    s = _moving_then_still(rate_hz=20.0, moving_s=30.0, still_s=40.0)
    batch = fuse(s, smooth=False)
    live = StreamingFusion()
    rows = [live.update(s.t_s[k], s.gyro_rps[k], s.acc_mps2[k]) for k in range(len(s))]
    for c in ATTITUDE[:2] + ATTITUDE[3:5]:
        np.testing.assert_allclose([r[c] for r in rows], batch[c], rtol=0, atol=1e-9, err_msg=c)
    _, density = forward_estimate_learning(s.t_s, s.gyro_rps, s.acc_mps2)
    assert live.rest_noise.density == density > GIVEN


def test_a_csv_forward_only_in_chunks_is_the_whole_files_forward_pass(tmp_path):
    """Over 65,536 rows (two chunks), the figure raised in the first: the CLI's rows are
    fuse(smooth=False)'s on the same file, to the CSV's nine digits, and it says the figure."""
    s = _moving_then_still(rate_hz=100.0, moving_s=60.0, still_s=640.0)
    src, out = tmp_path / "s.csv", tmp_path / "r.csv"
    _write_csv(src, s)
    res = fuse_forward_only(src, out)
    assert res.returncode == 0, res.stderr
    said = re.search(r"gyro noise density ([0-9.]+) deg/s/sqrt\(Hz\), learnt at rest after ([0-9]+) s", res.stdout)
    assert said, res.stdout
    assert abs(float(said[1]) / 0.1 - 1.0) < 0.05 and 70 <= int(said[2]) <= 75, res.stdout
    (samples,) = iter_sample_chunks(src, rows=len(s))
    want = fuse(samples, smooth=False)
    with open(out) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(s) > 65_536
    for c in ("roll_deg", "pitch_deg", "roll_std_deg", "pitch_std_deg"):
        got = np.array([float(r[c]) for r in rows])
        np.testing.assert_allclose(got, want[c], rtol=2e-8, atol=1e-7, err_msg=c)


def test_a_boards_figure_is_kept():
    """The board's datasheet figure is known (FilterParams.for_board): its live session and its
    dumps' forward pass do not learn one, however noisy its gyro looks standing still."""
    t, gyro, acc = _still(100.0, 60.0, 3.0 * BOARD_DENSITY, seed=6)
    board = FilterParams.for_board(100.0)
    live = LiveFuser(board_serial=77, rate_hz=100.0)
    assert live.engine.rest_noise is None and live.engine.gyro_noise_density == board.gyro_noise_density
    si = {"gyro_rps": gyro, "acc_mps2": acc, **{k: np.full((len(t), 3), np.nan) for k in ("mag_ut",)}}
    si.update({k: np.full(len(t), np.nan) for k in ("pressure_pa", "diff_pressure_pa", "temp_c")})
    kept, learning = LiveChunk(board), LiveChunk(replace(board, gyro_noise_from_rest=True))
    kept.push(t, si, [], None)
    learning.push(t, si, [], None)
    assert kept.gyro_noise_density == board.gyro_noise_density
    assert abs(learning.gyro_noise_density / (3.0 * BOARD_DENSITY) - 1.0) < 0.05  # what it would have learnt
    batch = fuse(Samples(t_s=t, gyro_rps=gyro, acc_mps2=acc), smooth=False, params=board)
    _, density = forward_estimate_learning(t, gyro, acc, params=board)
    assert density == board.gyro_noise_density and np.isfinite(batch["roll_deg"][1:]).all()
