"""Where the board stands still: the periods calibration, gyro bias and the airspeed zero use.

Still means neither rotating nor accelerating: the windowed spread of the accelerometer is at its
noise floor and the angular rate, bias removed, is near zero. The gyro bias is not known before
calibration, so it is estimated from the quiet samples of a first pass (a constant rotation about
the vertical would otherwise look still: acc constant and gyro spread small).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

ACC_SPREAD_MIN_MPS2 = 0.03  # never call anything below this "moving": a few LSB of the ADIS16209
GYRO_SPREAD_MIN_RPS = np.deg2rad(0.5)  # about two LSB of the ADIS16100
GYRO_RATE_MAX_RPS = np.deg2rad(3.0)  # bias-removed rate above this is rotation, whatever the spread
NOISE_FACTOR = 4.0  # a window is still when its spread is within this factor of the floor
# ...and never above these, whatever the floor: a recording that is all motion (a rough road,
# no stop) has a "floor" of motion, and four times it is not rest
ACC_SPREAD_MAX_MPS2 = 0.15
GYRO_SPREAD_MAX_RPS = np.deg2rad(1.5)


@dataclass(frozen=True)
class StillPeriod:
    """A run of still samples [start, stop) with its duration."""

    start: int
    stop: int
    duration_s: float


def _window_len(t_s: np.ndarray, window_s: float) -> int:
    if t_s.shape[0] < 2:
        return 1
    return window_len(float(np.median(np.diff(t_s))), window_s)


def window_len(dt_s: float, window_s: float) -> int:
    """The still test's window in samples at the median sample interval dt_s: odd, at least three."""
    return max(3, int(round(window_s / dt_s)) | 1)


def _moving_std(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving standard deviation (N, k) -> (N,), the norm over columns; NaN-safe edges."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    half = n // 2
    pad = np.pad(x, ((half, half), (0, 0)), mode="edge")
    c1 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), pad]), axis=0)
    c2 = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), pad * pad]), axis=0)
    s1 = c1[n:] - c1[:-n]
    s2 = c2[n:] - c2[:-n]
    var = np.maximum(s2 / n - (s1 / n) ** 2, 0.0)
    return np.sqrt(var.sum(axis=1))


def still_mask(
    t_s: np.ndarray,
    acc_mps2: np.ndarray,
    gyro_rps: np.ndarray,
    *,
    window_s: float = 1.0,
    gyro_bias_rps: np.ndarray | None = None,
) -> np.ndarray:
    """Boolean (N,) mask of samples where the board is still.

    Thresholds adapt to the recording's own noise floor (a low percentile of the windowed
    spread) but never drop below a few LSB, so a quiet recording is not split by its noise.
    """
    t_s = np.asarray(t_s, dtype=np.float64)
    n = t_s.shape[0]
    if n == 0:
        return np.zeros(0, dtype=bool)
    w = _window_len(t_s, window_s)
    finite, gyro_f, acc_spread, gyro_spread = spreads(acc_mps2, gyro_rps, w)
    acc_thr, gyro_thr = spread_thresholds(float(np.percentile(acc_spread, 10)), float(np.percentile(gyro_spread, 10)))
    quiet = finite & (acc_spread <= acc_thr) & (gyro_spread <= gyro_thr)
    if gyro_bias_rps is None:
        gyro_bias_rps = np.median(gyro_f[quiet], axis=0) if quiet.any() else np.zeros(3)
    return quiet & not_rotating(gyro_f, gyro_bias_rps, w)


def spreads(acc_mps2: np.ndarray, gyro_rps: np.ndarray, w: int) -> tuple[np.ndarray, ...]:
    """(finite, gyro with non-finite rows zeroed, the accelerometer's and the gyro's moving spread
    over w samples): the still test's inputs, for a whole recording or (fusion.dp_zero_pass) a
    block of it with w // 2 rows either side."""
    acc = np.asarray(acc_mps2, dtype=np.float64)
    gyro = np.asarray(gyro_rps, dtype=np.float64)
    finite = np.all(np.isfinite(acc), axis=1) & np.all(np.isfinite(gyro), axis=1)
    acc_f = np.where(finite[:, None], acc, 0.0)
    gyro_f = np.where(finite[:, None], gyro, 0.0)
    return finite, gyro_f, _moving_std(acc_f, w), _moving_std(gyro_f, w)


def spread_thresholds(acc_spread_p10: float, gyro_spread_p10: float) -> tuple[float, float]:
    """The still test's spread limits from the recording's 10th percentiles of the spreads."""
    acc_thr = min(ACC_SPREAD_MAX_MPS2, max(ACC_SPREAD_MIN_MPS2, NOISE_FACTOR * acc_spread_p10))
    gyro_thr = min(GYRO_SPREAD_MAX_RPS, max(GYRO_SPREAD_MIN_RPS, NOISE_FACTOR * gyro_spread_p10))
    return acc_thr, gyro_thr


def not_rotating(gyro_f: np.ndarray, gyro_bias_rps: np.ndarray, w: int) -> np.ndarray:
    """The bias-removed rate under GYRO_RATE_MAX_RPS over the same window, so the ends of a slow
    rotation are not "still"."""
    rate = np.linalg.norm(gyro_f - np.asarray(gyro_bias_rps), axis=1)
    return _moving_max(rate, w) <= GYRO_RATE_MAX_RPS


def _moving_max(x: np.ndarray, n: int) -> np.ndarray:
    half = n // 2
    pad = np.pad(x, (half, half), mode="edge")
    view = np.lib.stride_tricks.sliding_window_view(pad, n)
    return view.max(axis=1)


def still_periods(t_s: np.ndarray, mask: np.ndarray, *, min_duration_s: float = 2.0) -> list[StillPeriod]:
    """Runs of True in `mask` lasting at least `min_duration_s`."""
    t_s = np.asarray(t_s, dtype=np.float64)
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:
        return []
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    dt = float(np.median(np.diff(t_s))) if t_s.size > 1 else 0.0
    out = []
    for a, b in zip(starts, stops):
        dur = float(t_s[b - 1] - t_s[a]) + dt
        if dur >= min_duration_s:
            out.append(StillPeriod(int(a), int(b), dur))
    return out


STEADY_FORCE_MPS2 = 0.05  # a second's mean force this close to its neighbours': not accelerating
BLOCK_S = 1.0  # the gyro noise's blocks: a second of samples
MIN_STILL_S = 10.0  # quiet blocks needed before the gyro's noise is read from them


def block_length(dt_s: float) -> int:
    """Samples in a one-second block at the sample interval dt_s (at least five: a line and its residual)."""
    return max(5, int(round(BLOCK_S / dt_s))) if dt_s > 0.0 else 5


def block_stats(g: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per block of (m, n, 3) gyro (rad/s) and force (m/s^2) samples: (finite, mean force (m, 3), the
    force's spread, the mean rate's norm, the rate's variance about its straight line): what
    `gyro_noise_density_at_rest` and `RestNoise` decide on.

    The variance is the spread about the block's straight-line fit (a rate that changes steadily
    within the second is motion, not noise), pooled over the axes: for white noise chi-square with
    k = 3 (n - 2) degrees of freedom over k (`density_from_variances`)."""
    n = g.shape[1]
    ok = np.isfinite(g).all(axis=(1, 2)) & np.isfinite(a).all(axis=(1, 2))
    a_mean = a.mean(axis=1)
    acc_spread = np.linalg.norm(np.where(ok[:, None, None], a, 0.0).std(axis=1), axis=1)
    rate = np.linalg.norm(g.mean(axis=1), axis=1)
    x = np.arange(n) - (n - 1) / 2.0
    q = g - g.mean(axis=1, keepdims=True)
    slope = (q * x[None, :, None]).sum(axis=1) / float(x @ x)
    resid = q - slope[:, None, :] * x[None, :, None]
    var = np.sum(resid**2, axis=(1, 2)) / (3 * (n - 2))
    return ok, a_mean, acc_spread, rate, var


def density_from_variances(median_var: float, n: int, dt_s: float) -> float:
    """The white-noise density (rad/s/sqrt(Hz)) from the median of the blocks' variances: the median
    of chi-square over k is (1 - 2 / 9k)^3 (Wilson-Hilferty), and a density d reads a spread of
    d / sqrt(dt) per sample."""
    k = 3 * (n - 2)
    return float(np.sqrt(median_var / (1.0 - 2.0 / (9.0 * k)) ** 3 * dt_s))


def gyro_noise_density_at_rest(
    t_s: np.ndarray, gyro_rps: np.ndarray, acc_mps2: np.ndarray, *, min_still_s: float = MIN_STILL_S
) -> float:
    """The gyro's white-noise density (rad/s/sqrt(Hz)) as the recording shows it where it neither
    turns nor accelerates: the rate's spread about its straight line within one-second blocks whose mean
    rate is under GYRO_RATE_MAX_RPS, whose force spreads no more than `still_mask` allows
    (`spread_thresholds`, on the recording's floor) and whose mean force is within STEADY_FORCE_MPS2
    of both neighbours', its median over the blocks (pooled over the axes; the blocks that still held
    some motion do not count), times sqrt(dt) (`density_from_variances`). Quantisation and vibration
    count: the filter sees them too. Blocks, not `still_mask`: its per-sample spread limit
    (GYRO_SPREAD_MAX_RPS) is below a 100 Hz ADIS16100's own noise. NaN with under min_still_s of
    such blocks. The whole file's: `RestNoise` is the same as the samples come (the live filter's)."""
    t = np.asarray(t_s, dtype=np.float64)
    if t.shape[0] < 3:
        return float("nan")
    dt = float(np.median(np.diff(t)))
    n = block_length(dt)
    m = t.shape[0] // n
    if m < 3:
        return float("nan")
    g = np.asarray(gyro_rps, dtype=np.float64)[: m * n].reshape(m, n, 3)
    a = np.asarray(acc_mps2, dtype=np.float64)[: m * n].reshape(m, n, 3)
    ok, a_mean, acc_spread, rate, var = block_stats(g, a)
    step = np.linalg.norm(np.diff(a_mean, axis=0), axis=1)
    steady = np.zeros(m, dtype=bool)
    steady[1:-1] = (step[:-1] < STEADY_FORCE_MPS2) & (step[1:] < STEADY_FORCE_MPS2)
    # the force's spread within the block at the recording's floor, as `still_mask` has it (a car
    # driving on shakes its accelerometer; standing, only the sensor's noise is left)
    acc_thr, _ = spread_thresholds(float(np.percentile(acc_spread[ok], 10)) if ok.any() else 0.0, 0.0)
    quiet = ok & steady & (acc_spread <= acc_thr) & (rate < GYRO_RATE_MAX_RPS)
    if quiet.sum() * n * dt < min_still_s:
        return float("nan")
    return density_from_variances(float(np.median(var[quiet])), n, dt)


PROBE_SAMPLES = 5  # RestNoise's block length from the median of the first four intervals (a block has five or more)


class RestNoise:
    """`gyro_noise_density_at_rest` as the samples come, for the forward filter (live, `--forward-only`,
    `fuse(smooth=False)`), which cannot read the future: `density` is the figure to use from here on.

    The same one-second blocks and the same tests (`block_stats`), each decided once, when the block
    after it has come (its steady force is against both neighbours): the force's floor is the 10th
    percentile of the blocks so far, not the whole file's. Once min_still_s of quiet blocks have
    come, `density` is their running median (`density_from_variances`), never below the figure
    given. The sample interval (block length and sqrt(dt)) is the median of the first four intervals.
    `feed` says from which of its samples a new figure holds: a driver cuts its filter's run there,
    so the numbers do not depend on how the samples were batched."""

    def __init__(self, given_density: float, *, min_still_s: float = MIN_STILL_S):
        self.given = float(given_density)
        self.density = self.given  # the figure the filter uses now
        self.raised_at_s: float | None = None  # the time of the sample after which it was first raised
        self.quiet_blocks = 0
        self._min_still_s = float(min_still_s)
        self._probe: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._dt = math.nan
        self._n = 0
        self._g = self._a = np.empty((0, 3))
        self._fill = 0  # samples of the current block held in _g, _a
        self._spreads: list[float] = []  # the finite blocks' force spreads, sorted (the floor)
        self._vars: list[float] = []  # the quiet blocks' rate variances, sorted (the median)
        self._last: list[tuple] = []  # the two blocks before the newest: (ok, mean force, spread, rate, var)

    def feed(self, t_s: np.ndarray, gyro_rps: np.ndarray, acc_mps2: np.ndarray) -> list[tuple[int, float]]:
        """Take the next samples (time order); returns (k, density): from sample k of these on (k may
        be len(t_s): from the next call's first) the filter's figure is density."""
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        g = np.asarray(gyro_rps, dtype=np.float64).reshape(-1, 3)
        a = np.asarray(acc_mps2, dtype=np.float64).reshape(-1, 3)
        size = t.shape[0]
        changes: list[tuple[int, float]] = []
        if size == 0:
            return changes
        i = 0
        if self._n == 0:  # the block length is not known yet: the first samples
            i = min(size, PROBE_SAMPLES - len(self._probe))
            self._probe.extend((float(t[k]), g[k], a[k]) for k in range(i))
            if len(self._probe) < PROBE_SAMPLES:
                return changes
            self._dt = float(np.median(np.diff([p[0] for p in self._probe])))
            self._n = block_length(self._dt)
            self._g, self._a = np.empty((self._n, 3)), np.empty((self._n, 3))
            self._g[:PROBE_SAMPLES] = [p[1] for p in self._probe]
            self._a[:PROBE_SAMPLES] = [p[2] for p in self._probe]
            self._fill, self._probe = PROBE_SAMPLES, []
        n = self._n
        if self._fill > 0:  # the block begun in an earlier call (or by the first samples)
            take = min(size - i, n - self._fill)
            self._g[self._fill : self._fill + take] = g[i : i + take]
            self._a[self._fill : self._fill + take] = a[i : i + take]
            self._fill += take
            i += take
            if self._fill < n:
                return changes
            self._blocks(self._g[None], self._a[None], i, t, changes)
            self._fill = 0
        m = (size - i) // n
        if m:
            self._blocks(g[i : i + m * n].reshape(m, n, 3), a[i : i + m * n].reshape(m, n, 3), i + n, t, changes)
            i += m * n
        self._fill = size - i
        self._g[: self._fill], self._a[: self._fill] = g[i:], a[i:]
        return changes

    def _blocks(self, g, a, first, t, changes) -> None:
        """Decide the blocks before these (m, n, 3) ones; a new figure holds from sample first + j n."""
        ok, a_mean, spread, rate, var = (v.tolist() for v in block_stats(g, a))
        for j in range(len(ok)):
            if self._decide((ok[j], a_mean[j], spread[j], rate[j], var[j])):
                k = first + j * self._n
                changes.append((k, self.density))
                if self.raised_at_s is None:
                    self.raised_at_s = float(t[k - 1])

    def _decide(self, newest: tuple) -> bool:
        """The block before `newest` decided (quiet or not) now that its neighbours are known;
        True when that changes `density`."""
        if newest[0]:
            bisect.insort(self._spreads, newest[2])
        self._last.append(newest)
        if len(self._last) < 3:
            return False
        before, block, after = self._last
        del self._last[0]
        steady = (
            _step_mps2(before[1], block[1]) < STEADY_FORCE_MPS2 and _step_mps2(block[1], after[1]) < STEADY_FORCE_MPS2
        )
        acc_thr, _ = spread_thresholds(_percentile_sorted(self._spreads, 10.0), 0.0)
        if not (block[0] and steady and block[2] <= acc_thr and block[3] < GYRO_RATE_MAX_RPS):
            return False
        bisect.insort(self._vars, block[4])
        self.quiet_blocks += 1
        if self.quiet_blocks * self._n * self._dt < self._min_still_s:
            return False
        density = max(self.given, density_from_variances(_percentile_sorted(self._vars, 50.0), self._n, self._dt))
        if density == self.density:
            return False
        self.density = density
        return True


def _step_mps2(u, v) -> float:
    """|u - v| of two mean forces (NaN when either is)."""
    return math.sqrt((u[0] - v[0]) ** 2 + (u[1] - v[1]) ** 2 + (u[2] - v[2]) ** 2)


def _percentile_sorted(values: list[float], q: float) -> float:
    """np.percentile(values, q) (linear) of an already sorted list; 0.0 when it is empty."""
    if not values:
        return 0.0
    pos = q / 100.0 * (len(values) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(values) - 1)
    return values[lo] + (values[hi] - values[lo]) * (pos - lo)
