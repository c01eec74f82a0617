"""The pitot's zero over a whole file in bounded memory: `airdata.learn_dp_zero`, from passes over
the file's chunks instead of its arrays (`mrec fuse --csv`'s first pass, fusion.windowed).

Why passes: the still test's thresholds are whole-file statistics (the 10th percentiles of the
moving spreads, the median gyro of the quiet rows, the sample interval's median), and so are the
zero's noise and each still period's median and spread; a window cannot see them, and keeping
every row grows with the file (72 bytes a row before). So:

1. one pass over the chunks writes the columns the test needs (time, gyro, accelerometer, dp, GPS
   speed: 72 bytes a row) to an anonymous temporary file, deleted when done;
2. once the sample interval is known, one pass writes every row's two moving spreads (and
   whether its sensors are finite: 24 bytes a row) to a second temporary file;
3. every statistic is found exactly by fusion.order_stats (histogram passes over those files,
   BLOCK_ROWS rows at a time), in the order the test needs them; the moving spreads, the rotation
   test and the GPS test are computed per block with the rows either side they reach.

What is held at once: one block and its margins, the order statistics' histograms and at most
`cap` values, and the still periods found (a few numbers each: DpZero keeps them anyway). The
result equals `airdata.learn_dp_zero` over the whole arrays: the same order statistics, the same
arithmetic per row; only the moving spreads' cumulative sums start at a block's margin instead of
the file's first row (a rounding difference of about 1e-15 relative, which moves a row across a
threshold only if it lies within that of it). tests/fusion/test_dp_zero_pass.py holds it.
Disk: 96 bytes a row in the temporary directory while the pass runs (96 MB for a million rows).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterable

import numpy as np

from fusion import order_stats
from fusion.airdata import GPS_NEAR_S, MIN_STILL_S, DpZero, calm_of, moving_by_gps
from fusion.samples import Samples
from fusion.stillness import not_rotating, spread_thresholds, spreads, window_len

BLOCK_ROWS = 65_536
STILL_WINDOW_S = 1.0  # fusion.stillness.still_mask's default window
MAD_TO_SIGMA = 1.4826
_T, _GYRO, _ACC, _DP, _SPEED = 0, slice(1, 4), slice(4, 7), 7, 8
_WIDTH = 9  # float64 columns of a spilled row (72 bytes)


class _Spill:
    """Rows of `width` float64 columns in an anonymous temporary file, read back by row ranges."""

    def __init__(self, width: int) -> None:
        self._file = tempfile.TemporaryFile(prefix="mrec-dp-zero-")
        self.width, self.n = width, 0

    def append(self, rows: np.ndarray) -> None:
        self._file.seek(0, 2)
        self._file.write(np.ascontiguousarray(rows, dtype=np.float64).tobytes())
        self.n += rows.shape[0]

    def append_samples(self, chunk: Samples) -> None:
        """The still test's columns of a chunk: time, gyro, accelerometer, dp, GPS speed."""
        speed = np.full(len(chunk), np.nan) if chunk.gps_speed_mps is None else chunk.gps_speed_mps
        self.append(np.column_stack([chunk.t_s, chunk.gyro_rps, chunk.acc_mps2, chunk.diff_pressure_pa, speed]))

    def rows(self, a: int, b: int) -> np.ndarray:
        """Rows [a, b) as a (b - a, width) float64 array."""
        self._file.seek(a * self.width * 8)
        return np.frombuffer(self._file.read((b - a) * self.width * 8), dtype=np.float64).reshape(-1, self.width)

    def close(self) -> None:
        self._file.close()


def learn_dp_zero_streamed(
    chunks: Iterable[Samples],
    *,
    block_rows: int = BLOCK_ROWS,
    cap: int = order_stats.CAP,
    bins: int = order_stats.BINS,
) -> DpZero | None:
    """`airdata.learn_dp_zero` of the chunks put together (in time order), in bounded memory; None
    when there is nothing to learn: no differential or no static pressure column (no airspeed),
    one of them without a single value, or under three rows."""
    spill = _Spill(_WIDTH)
    try:
        has_static = has_dp = False
        for chunk in chunks:
            if chunk.diff_pressure_pa is None or chunk.pressure_pa is None:
                return None
            has_static = has_static or bool(np.isfinite(chunk.pressure_pa).any())
            has_dp = has_dp or bool(np.isfinite(chunk.diff_pressure_pa).any())
            if len(chunk):
                spill.append_samples(chunk)
        if not (has_static and has_dp) or spill.n <= 2:
            return None
        return _Learner(spill, block_rows, {"cap": cap, "bins": bins}).dp_zero()
    finally:
        spill.close()


class _Learner:
    """`airdata.learn_dp_zero` step by step over the spilled rows (see the module's docstring)."""

    def __init__(self, spill: _Spill, block_rows: int, select: dict):
        self.spill, self.n, self.block, self.select = spill, spill.n, max(int(block_rows), 1), select

    def passes(self, rows_of: Callable[[int, int], np.ndarray], a: int = 0, b: int | None = None):
        """A re-readable stream of rows_of(block) over rows [a, b), for fusion.order_stats."""
        b = self.n if b is None else b
        return lambda: (rows_of(i, min(i + self.block, b)) for i in range(a, b, self.block))

    def dp_zero(self) -> DpZero:
        # the sample interval (stillness._window_len and still_periods: the median of diff(t))
        self.dt_s = float(order_stats.median(self.passes(self._diffs, 0, self.n - 1), **self.select)[0])
        self.w = window_len(self.dt_s, STILL_WINDOW_S)
        # the moving spreads once per row (finite, acc spread, gyro spread: 24 bytes a row on disk)
        self.derived = _Spill(3)
        try:
            for a in range(0, self.n, self.block):
                b = min(a + self.block, self.n)
                ext, k = self._around(a, b, self.w // 2, 0.0)
                finite, _, acc_spread, gyro_spread = spreads(ext[:, _ACC], ext[:, _GYRO], self.w)
                own = slice(k, k + b - a)
                self.derived.append(np.column_stack([finite[own], acc_spread[own], gyro_spread[own]]))
            return self._from_spreads()
        finally:
            self.derived.close()

    def _from_spreads(self) -> DpZero:
        spread_cols = self.passes(lambda a, b: self.derived.rows(a, b)[:, 1:])
        p10, _ = order_stats.percentile(spread_cols, 10, n=self.n, **self.select)
        self.acc_thr, self.gyro_thr = spread_thresholds(float(p10[0]), float(p10[1]))
        n_quiet = order_stats.count(self.passes(self._quiet_gyro))
        quiet_gyro = self.passes(self._quiet_gyro)
        self.bias = order_stats.median(quiet_gyro, n=n_quiet, **self.select)[0] if n_quiet else np.zeros(3)
        periods = [(p, self._period_stats(*p)) for p in self._still_periods()]
        if len(periods) >= 2:
            periods = calm_of(periods, np.array([spread for _, (_, spread) in periods]))
        if not periods:
            return DpZero(np.zeros(0), np.zeros(0), float("nan"), 0)
        medians = np.array([median for _, (median, _) in periods])
        periods = [p for p, _ in periods]
        t_ends = [(self.spill.rows(a, a + 1)[0, _T], self.spill.rows(b - 1, b)[0, _T]) for a, b in periods]
        centres = np.array([0.5 * (t0 + t1) for t0, t1 in t_ends])

        def resid(a: int, b: int) -> np.ndarray:
            rows = self.spill.rows(a, b)
            return rows[:, _DP] - np.interp(rows[:, _T], centres, medians)

        noise = self._mad_sigma([self.passes(resid, a, b) for a, b in periods])
        return DpZero(centres, medians, noise, len(periods))

    def _diffs(self, a: int, b: int) -> np.ndarray:
        return np.diff(self.spill.rows(a, b + 1)[:, _T])

    def _around(self, a: int, b: int, margin_rows: int, margin_s: float) -> tuple[np.ndarray, int]:
        """Rows [a, b) with more than margin_rows rows and margin_s seconds either side (fewer at
        the file's ends), and where row a is in them."""
        before = after = margin_rows + 1
        while True:
            lo, hi = max(0, a - before), min(self.n, b + after)
            ext = self.spill.rows(lo, hi)
            t = ext[:, _T]
            low_ok = lo == 0 or (a - lo > margin_rows and t[0] < t[a - lo] - margin_s)
            high_ok = hi == self.n or (hi - b > margin_rows and t[-1] > t[b - 1 - lo] + margin_s)
            if low_ok and high_ok:
                return ext, a - lo
            before, after = before * (1 if low_ok else 2), after * (1 if high_ok else 2)

    def _quiet(self, a: int, b: int) -> np.ndarray:
        finite, acc_spread, gyro_spread = self.derived.rows(a, b).T
        return (finite > 0) & (acc_spread <= self.acc_thr) & (gyro_spread <= self.gyro_thr)

    def _quiet_gyro(self, a: int, b: int) -> np.ndarray:
        rows = self.spill.rows(a, b)
        finite = self.derived.rows(a, b)[:, 0] > 0
        gyro_f = np.where(finite[:, None], rows[:, _GYRO], 0.0)
        return gyro_f[self._quiet(a, b)]

    def _still(self, a: int, b: int) -> np.ndarray:
        """airdata.learn_dp_zero's mask over rows [a, b): still, dp finite, GPS not moving; the rate
        test's window and the nearest fix reach w // 2 rows and GPS_NEAR_S either side."""
        ext, k = self._around(a, b, self.w // 2, GPS_NEAR_S)
        finite = np.all(np.isfinite(ext[:, _ACC]), axis=1) & np.all(np.isfinite(ext[:, _GYRO]), axis=1)
        gyro_f = np.where(finite[:, None], ext[:, _GYRO], 0.0)
        own = slice(k, k + b - a)
        mask = self._quiet(a, b) & not_rotating(gyro_f, self.bias, self.w)[own]
        return mask & np.isfinite(ext[own, _DP]) & ~moving_by_gps(ext[:, _T], ext[:, _SPEED])[own]

    def _still_periods(self) -> list[tuple[int, int]]:
        """stillness.still_periods(t, mask, min_duration_s=MIN_STILL_S) over the blocks: [start, stop)."""
        runs: list[tuple[int, int]] = []
        start = None
        for a in range(0, self.n, self.block):
            b = min(a + self.block, self.n)
            mask = self._still(a, b)
            edges = np.diff(np.concatenate([[start is not None], mask]).astype(np.int8))
            for i in np.flatnonzero(edges):
                if edges[i] == 1:
                    start = a + int(i)
                else:
                    runs.append((start, a + int(i)))
                    start = None
        if start is not None:
            runs.append((start, self.n))
        out = []
        for a, b in runs:
            duration_s = float(self.spill.rows(b - 1, b)[0, _T] - self.spill.rows(a, a + 1)[0, _T]) + self.dt_s
            if duration_s >= MIN_STILL_S:
                out.append((a, b))
        return out

    def _period_stats(self, a: int, b: int) -> tuple[float, float]:
        """(median dp, robust sigma of dp) of one still period: np.median and airdata._mad_sigma."""
        if b - a <= self.select["cap"]:
            dp = self.spill.rows(a, b)[:, _DP].copy()
            centre = np.median(dp)
            return float(centre), float(MAD_TO_SIGMA * np.median(np.abs(dp - centre)))
        dp = self.passes(lambda i, j: self.spill.rows(i, j)[:, _DP], a, b)
        return float(order_stats.median(dp, **self.select)[0]), self._mad_sigma([dp])

    def _mad_sigma(self, streams: list) -> float:
        """1.4826 median |x - median(x)| over the streams put together."""

        def joined(transform=lambda x: x):
            return lambda: (transform(x) for s in streams for x in s())

        centre = order_stats.median(joined(), **self.select)[0]
        return float(MAD_TO_SIGMA * order_stats.median(joined(lambda x: np.abs(x - centre)), **self.select)[0])
