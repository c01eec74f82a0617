"""Where the board stands still: the periods calibration, gyro bias and the airspeed zero use.

Still means neither rotating nor accelerating: the windowed spread of the accelerometer is at its
noise floor and the angular rate, bias removed, is near zero. The gyro bias is not known before
calibration, so it is estimated from the quiet samples of a first pass (a constant rotation about
the vertical would otherwise look still: acc constant and gyro spread small).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fusion.jit import jit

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


# a block's statistics (`block_stats`): a row of these
B_OK, B_FORCE, B_SPREAD, B_RATE, B_VAR = 0, 1, 4, 5, 6  # B_FORCE: the mean force's x; y and z follow
BLOCK_FIELDS = 7


@jit
def block_stats(g, a, i0, m, n, out):
    """Blocks k = 0..m-1 of n samples from row i0 of g and a ((N, 3): rad/s, m/s^2, contiguous) into
    out[k]: all finite (1.0 or 0.0), the mean force (3), its spread (the norm of the axes' standard
    deviations), the mean rate's norm and the rate's variance about its straight line: what
    `gyro_noise_density_at_rest` and `RestNoise` decide on. Compiled: a pass over each block, the
    same numbers however the blocks were batched.

    The variance is the spread about the block's straight-line fit (a rate that changes steadily
    within the second is motion, not noise), pooled over the axes: for white noise chi-square with
    k = 3 (n - 2) degrees of freedom over k (`density_from_variance`)."""
    half = (n - 1) / 2.0
    sxx = 0.0
    for j in range(n):
        sxx += (j - half) * (j - half)
    for k in range(m):
        r0 = i0 + k * n
        ok = 1.0
        spread2, rate2, var = 0.0, 0.0, 0.0
        for c in range(3):
            sa, sg = 0.0, 0.0
            for j in range(n):
                if not (math.isfinite(g[r0 + j, c]) and math.isfinite(a[r0 + j, c])):
                    ok = 0.0
                sa += a[r0 + j, c]
                sg += g[r0 + j, c]
            ma, mg = sa / n, sg / n
            out[k, B_FORCE + c] = ma
            da, sxq = 0.0, 0.0
            for j in range(n):
                d = a[r0 + j, c] - ma
                da += d * d
                sxq += (j - half) * (g[r0 + j, c] - mg)
            spread2 += da / n
            rate2 += mg * mg
            slope = sxq / sxx
            for j in range(n):
                e = g[r0 + j, c] - mg - slope * (j - half)
                var += e * e
        out[k, B_OK] = ok
        out[k, B_SPREAD] = math.sqrt(spread2)
        out[k, B_RATE] = math.sqrt(rate2)
        out[k, B_VAR] = var / (3 * (n - 2))


@jit
def density_from_variance(median_var, n, dt_s):
    """The white-noise density (rad/s/sqrt(Hz)) from the median of the blocks' variances: the median
    of chi-square over k is (1 - 2 / 9k)^3 of its mean (Wilson-Hilferty), and a density d reads a
    spread of d / sqrt(dt) per sample."""
    k = 3 * (n - 2)
    return math.sqrt(median_var / (1.0 - 2.0 / (9.0 * k)) ** 3 * dt_s)


def _blocks_of(t_s, gyro_rps, acc_mps2) -> tuple[float, int, np.ndarray]:
    """(dt, n, the whole file's block statistics) for gyro_noise_density_at_rest."""
    t = np.asarray(t_s, dtype=np.float64)
    dt = float(np.median(np.diff(t)))
    n = block_length(dt)
    m = t.shape[0] // n
    stats = np.empty((m, BLOCK_FIELDS))
    g = np.ascontiguousarray(gyro_rps, dtype=np.float64).reshape(-1, 3)
    a = np.ascontiguousarray(acc_mps2, dtype=np.float64).reshape(-1, 3)
    block_stats(g, a, 0, m, n, stats)
    return dt, n, stats


def gyro_noise_density_at_rest(
    t_s: np.ndarray, gyro_rps: np.ndarray, acc_mps2: np.ndarray, *, min_still_s: float = MIN_STILL_S
) -> float:
    """The gyro's white-noise density (rad/s/sqrt(Hz)) as the recording shows it where it neither
    turns nor accelerates: the rate's spread about its straight line within one-second blocks whose mean
    rate is under GYRO_RATE_MAX_RPS, whose force spreads no more than `still_mask` allows
    (`spread_thresholds`, on the recording's floor) and whose mean force is within STEADY_FORCE_MPS2
    of both neighbours', its median over the blocks (pooled over the axes; the blocks that still held
    some motion do not count), times sqrt(dt) (`density_from_variance`). Quantisation and vibration
    count: the filter sees them too. Blocks, not `still_mask`: its per-sample spread limit
    (GYRO_SPREAD_MAX_RPS) is below a 100 Hz ADIS16100's own noise. NaN with under min_still_s of
    such blocks. The whole file's: `RestNoise` is the same as the samples come (the live filter's)."""
    if np.shape(t_s)[0] < 3:
        return float("nan")
    dt, n, stats = _blocks_of(t_s, gyro_rps, acc_mps2)
    m = stats.shape[0]
    if m < 3:
        return float("nan")
    ok, force, spread, rate = (
        stats[:, B_OK] == 1.0,
        stats[:, B_FORCE : B_FORCE + 3],
        stats[:, B_SPREAD],
        stats[:, B_RATE],
    )
    step = np.linalg.norm(np.diff(force, axis=0), axis=1)
    steady = np.zeros(m, dtype=bool)
    steady[1:-1] = (step[:-1] < STEADY_FORCE_MPS2) & (step[1:] < STEADY_FORCE_MPS2)
    # the force's spread within the block at the recording's floor, as `still_mask` has it (a car
    # driving on shakes its accelerometer; standing, only the sensor's noise is left)
    acc_thr, _ = spread_thresholds(float(np.percentile(spread[ok], 10)) if ok.any() else 0.0, 0.0)
    quiet = ok & steady & (spread <= acc_thr) & (rate < GYRO_RATE_MAX_RPS)
    if quiet.sum() * n * dt < min_still_s:
        return float("nan")
    return float(density_from_variance(float(np.median(stats[quiet, B_VAR])), n, dt))


PROBE_SAMPLES = 5  # RestNoise's block length from the median of the first four intervals (a block has five or more)
FIGURE_STEP = 0.01  # RestNoise moves the filter's figure when its estimate is this much (relative) away
# RestNoise's state slots: blocks seen, quiet blocks, the figure in use, the figure given, dt, n,
# min_still_s, and the sizes of its two running quantiles' heaps (lower half as negatives, upper)
R_BLOCKS, R_QUIET, R_DENSITY, R_GIVEN, R_DT, R_N, R_MIN_STILL = 0, 1, 2, 3, 4, 5, 6
R_FLOOR_LO, R_FLOOR_HI, R_VAR_LO, R_VAR_HI = 7, 8, 9, 10
R_SLOTS = 11


class RestNoise:
    """`gyro_noise_density_at_rest` as the samples come, for the forward filter (live, `--forward-only`,
    `fuse(smooth=False)`), which cannot read the future: `density` is the figure to use from here on.

    The same one-second blocks and statistics (`block_stats`) and the same tests, each block decided
    once, when the block after it has come (its force is steady against both neighbours): the
    force's floor is the 10th percentile of the blocks so far, not the whole file's. Once
    min_still_s of quiet blocks have come, `density` is their running median's
    (`density_from_variance`), never below the figure given, moved when it is FIGURE_STEP away from
    the figure in use (each move cuts the driver's compiled loop; a smaller one does not show in the
    attitude). The sample interval (block length and sqrt(dt)) is the median of the first four
    intervals. `feed` says from which of its samples a new figure holds: a driver cuts its filter's
    run there, so the numbers do not depend on how the samples were batched. Compiled
    (`decide_blocks`): a few operations a block."""

    def __init__(self, given_density: float, *, min_still_s: float = MIN_STILL_S):
        self.raised_at_s: float | None = None  # the time of the sample after which it was first raised
        self._state = np.zeros(R_SLOTS)
        self._state[[R_DENSITY, R_GIVEN]] = float(given_density)
        self._state[R_MIN_STILL] = float(min_still_s)
        self._probe: list[tuple[float, np.ndarray, np.ndarray]] = []
        self._g = self._a = np.empty((0, 3))
        self._fill = 0  # samples of the current block held in _g, _a
        self._last = np.zeros((2, BLOCK_FIELDS))  # the two blocks before the newest
        self._heaps = np.zeros((4, 64))  # the floor's and the variances' running quantiles (heaps)

    @property
    def density(self) -> float:
        """The figure the filter uses now (rad/s/sqrt(Hz))."""
        return float(self._state[R_DENSITY])

    @property
    def quiet_blocks(self) -> int:
        return int(self._state[R_QUIET])

    def feed(self, t_s: np.ndarray, gyro_rps: np.ndarray, acc_mps2: np.ndarray) -> list[tuple[int, float]]:
        """Take the next samples (time order); returns (k, density): from sample k of these on (k may
        be len(t_s): from the next call's first) the filter's figure is density."""
        t = np.asarray(t_s, dtype=np.float64).reshape(-1)
        g = np.ascontiguousarray(gyro_rps, dtype=np.float64).reshape(-1, 3)
        a = np.ascontiguousarray(acc_mps2, dtype=np.float64).reshape(-1, 3)
        size = t.shape[0]
        changes: list[tuple[int, float]] = []
        i = 0
        if self._state[R_N] == 0.0:  # the block length is not known yet: the first samples
            i = min(size, PROBE_SAMPLES - len(self._probe))
            self._probe.extend((float(t[k]), g[k], a[k]) for k in range(i))
            if len(self._probe) < PROBE_SAMPLES:
                return changes
            dt = float(np.median(np.diff([p[0] for p in self._probe])))
            n = block_length(dt)
            self._state[R_DT], self._state[R_N] = dt, n
            self._g, self._a = np.empty((n, 3)), np.empty((n, 3))
            self._g[:PROBE_SAMPLES] = [p[1] for p in self._probe]
            self._a[:PROBE_SAMPLES] = [p[2] for p in self._probe]
            self._fill, self._probe = PROBE_SAMPLES, []
        n = int(self._state[R_N])
        if self._fill > 0:  # the block begun in an earlier call (or by the first samples)
            take = min(size - i, n - self._fill)
            self._g[self._fill : self._fill + take] = g[i : i + take]
            self._a[self._fill : self._fill + take] = a[i : i + take]
            self._fill += take
            i += take
            if self._fill < n:
                return changes
            self._blocks(self._g, self._a, 0, 1, i, t, changes)
            self._fill = 0
        m = (size - i) // n
        if m:
            self._blocks(g, a, i, m, i + n, t, changes)
            i += m * n
        self._fill = size - i
        self._g[: self._fill], self._a[: self._fill] = g[i:], a[i:]
        return changes

    def _blocks(self, g, a, i0: int, m: int, first: int, t, changes) -> None:
        """m blocks from row i0 of g, a; a figure decided at the j-th holds from sample first + j n."""
        need = int(self._state[R_BLOCKS]) + m
        if self._heaps.shape[1] < need:
            grown = np.zeros((4, 2 * need))
            grown[:, : self._heaps.shape[1]] = self._heaps
            self._heaps = grown
        stats = np.empty((m, BLOCK_FIELDS))
        block_stats(g, a, i0, m, int(self._state[R_N]), stats)
        at, value = np.empty(m, dtype=np.int64), np.empty(m)
        h = self._heaps
        count = decide_blocks(stats, m, first, self._state, self._last, h[0], h[1], h[2], h[3], at, value)
        for k, density in zip(at[:count].tolist(), value[:count].tolist()):
            changes.append((k, density))
            if self.raised_at_s is None:
                self.raised_at_s = float(t[k - 1])


@jit
def decide_blocks(stats, m, first, state, last, floor_lo, floor_hi, var_lo, var_hi, at, value):
    """RestNoise's decisions over m new blocks' statistics: each block before a new one decided
    (ok, steady against both neighbours, mean rate under GYRO_RATE_MAX_RPS, spread within the floor's
    limit of `spread_thresholds`: the 10th percentile of the finite blocks so far); the quiet ones'
    variances into the running median, and the figure moved (never below the given one) into
    at/value: the sample it holds from (first + j n) and the figure. Returns how many."""
    n = int(state[R_N])
    count = 0
    for k in range(m):
        if stats[k, B_OK] == 1.0:
            _quantile_insert(floor_lo, floor_hi, state, R_FLOOR_LO, R_FLOOR_HI, stats[k, B_SPREAD], 0.1)
        if state[R_BLOCKS] >= 2.0 and _is_quiet(last, stats, k, floor_lo, floor_hi, state):
            _quantile_insert(var_lo, var_hi, state, R_VAR_LO, R_VAR_HI, last[1, B_VAR], 0.5)
            state[R_QUIET] += 1.0
            if state[R_QUIET] * n * state[R_DT] >= state[R_MIN_STILL]:
                median = _quantile(var_lo, var_hi, state, R_VAR_LO, R_VAR_HI, 0.5)
                density = max(state[R_GIVEN], density_from_variance(median, n, state[R_DT]))
                if abs(density - state[R_DENSITY]) > FIGURE_STEP * state[R_DENSITY]:
                    state[R_DENSITY] = density
                    at[count], value[count] = first + k * n, density
                    count += 1
        for i in range(BLOCK_FIELDS):
            last[0, i] = last[1, i]
            last[1, i] = stats[k, i]
        state[R_BLOCKS] += 1.0
    return count


@jit
def _is_quiet(last, stats, k, floor_lo, floor_hi, state):
    """The block last[1] (last[0] before it, stats[k] after it) stands still."""
    if last[1, B_OK] != 1.0 or not last[1, B_RATE] < GYRO_RATE_MAX_RPS:
        return False
    before, after = 0.0, 0.0
    for c in range(3):
        before += (last[1, B_FORCE + c] - last[0, B_FORCE + c]) ** 2
        after += (stats[k, B_FORCE + c] - last[1, B_FORCE + c]) ** 2
    if not (math.sqrt(before) < STEADY_FORCE_MPS2 and math.sqrt(after) < STEADY_FORCE_MPS2):
        return False
    p10 = _quantile(floor_lo, floor_hi, state, R_FLOOR_LO, R_FLOOR_HI, 0.1)
    limit = min(ACC_SPREAD_MAX_MPS2, max(ACC_SPREAD_MIN_MPS2, NOISE_FACTOR * p10))  # spread_thresholds
    return last[1, B_SPREAD] <= limit


@jit
def _quantile_insert(lo, hi, state, n_lo, n_hi, x, q):
    """x into a running q-quantile: lo holds the smallest floor(q (N - 1)) + 1 values as a heap of
    their negatives (its top the largest of them), hi the rest as a heap (its top the smallest)."""
    nl, nh = int(state[n_lo]), int(state[n_hi])
    if nl > 0 and x <= -lo[0]:
        nl = _heap_push(lo, nl, -x)
    else:
        nh = _heap_push(hi, nh, x)
    target = int(math.floor(q * (nl + nh - 1))) + 1
    while nl > target:
        v, nl = _heap_pop(lo, nl)
        nh = _heap_push(hi, nh, -v)
    while nl < target:
        v, nh = _heap_pop(hi, nh)
        nl = _heap_push(lo, nl, -v)
    state[n_lo], state[n_hi] = nl, nh


@jit
def _quantile(lo, hi, state, n_lo, n_hi, q):
    """np.percentile(values, 100 q) (linear) of the values inserted; 0.0 with none."""
    nl, nh = int(state[n_lo]), int(state[n_hi])
    if nl == 0:
        return 0.0
    pos = q * (nl + nh - 1)
    below = -lo[0]
    above = hi[0] if nh > 0 else below
    return below + (above - below) * (pos - math.floor(pos))


@jit
def _heap_push(h, size, x):
    """x into the min-heap h[:size]; the new size."""
    i = size
    h[i] = x
    while i > 0:
        parent = (i - 1) // 2
        if h[parent] <= h[i]:
            break
        h[parent], h[i] = h[i], h[parent]
        i = parent
    return size + 1


@jit
def _heap_pop(h, size):
    """(the smallest of the min-heap h[:size], the new size)."""
    top = h[0]
    size -= 1
    h[0] = h[size]
    i = 0
    while True:
        left, smallest = 2 * i + 1, i
        if left < size and h[left] < h[smallest]:
            smallest = left
        if left + 1 < size and h[left + 1] < h[smallest]:
            smallest = left + 1
        if smallest == i:
            return top, size
        h[i], h[smallest] = h[smallest], h[i]
        i = smallest
