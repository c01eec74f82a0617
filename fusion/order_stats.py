"""Exact order statistics (medians, percentiles) of a stream too long to hold, read more than once.

Why: the pitot's still test takes percentiles and medians over the whole file (fusion.stillness,
fusion.airdata.learn_dp_zero), and `mrec fuse --csv` must find them without keeping the file.
Each pass over the stream narrows, by a histogram, the range of values that holds each wanted
rank; once at most `cap` values fall in it, one more pass keeps those and sorts them. The result
is np.sort(stream)[rank], exactly. The histogram is over the floats' order-preserving integer
keys (their bits), so every bin holds representable values, each pass narrows the range by
`bins` (a 64-bit key takes at most ceil(64 / log2(bins)) histograms), -0.0 equals 0.0 as in
numpy, and values piled on one float end as soon as the range is that float.
Memory: `bins` counts and at most `cap` values per column and rank, whatever the stream's length.
Passes: one to count, usually one histogram and one to collect (more only for values crowded
into a range narrower than the data's spread / bins^2).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

BINS = 4096
CAP = 65_536
_MIN_INT64 = np.int64(np.iinfo(np.int64).min)

# a re-readable stream: each call starts a new pass, giving chunks of shape (n,) or (n, columns)
Passes = Callable[[], Iterable[np.ndarray]]


def _keys(x: np.ndarray) -> np.ndarray:
    """int64 keys ordered as the floats are (negative floats' bits count down)."""
    bits = np.ascontiguousarray(x, dtype=np.float64).view(np.int64)
    return np.where(bits < 0, _MIN_INT64 - bits, bits)


def _value(key: int) -> float:
    bits = np.int64(key) if key >= 0 else _MIN_INT64 - np.int64(key)
    return float(np.array([bits], dtype=np.int64).view(np.float64)[0])


class _Rank:
    """The search for one rank of one column: the closed key range [lo, hi] that holds it, how
    many values lie below it and in it."""

    def __init__(self, rank: int, lo: int, hi: int, n_in: int):
        self.rank, self.lo, self.hi, self.below, self.n_in = rank, lo, hi, 0, n_in
        self.value: float | None = _value(lo) if lo == hi else None
        self.width = 1
        self.counts: np.ndarray | None = None
        self.kept: list[np.ndarray] = []

    def start_pass(self, bins: int, cap: int) -> None:
        self.kept, self.counts = [], None
        if self.n_in > cap:
            self.width = -(-(self.hi - self.lo + 1) // bins)  # Python ints: the span may be 2**64
            self.counts = np.zeros(-(-(self.hi - self.lo + 1) // self.width), dtype=np.int64)

    def feed(self, keys: np.ndarray) -> None:
        inside = keys[(keys >= self.lo) & (keys <= self.hi)]
        if self.counts is None:
            self.kept.append(inside)
            return
        offset = inside.view(np.uint64) - np.uint64(self.lo % 2**64)  # wraps to the exact distance
        self.counts += np.bincount((offset // np.uint64(self.width)).astype(np.int64), minlength=self.counts.size)

    def end_pass(self) -> None:
        if self.counts is None:
            keys = np.sort(np.concatenate(self.kept)) if self.kept else np.zeros(0, np.int64)
            self.value = _value(int(keys[self.rank - self.below]))
            self.kept = []
            return
        cum = np.cumsum(self.counts)
        j = int(np.searchsorted(cum, self.rank - self.below, side="right"))
        self.below += int(cum[j - 1]) if j else 0
        self.lo = self.lo + j * self.width
        self.hi = min(self.hi, self.lo + self.width - 1)
        self.n_in = int(self.counts[j])
        if self.lo == self.hi:
            self.value = _value(self.lo)


def order_statistics(
    passes: Passes, ranks: Sequence[int], *, bins: int = BINS, cap: int = CAP
) -> tuple[np.ndarray, int]:
    """(values, n): values[i, c] is np.sort(column c of the stream)[ranks[i]] (0-based, negative
    counts from the end; values[i] for a stream of 1-D chunks), n the stream's length. Every value
    must be finite (a ValueError says so)."""
    if bins < 2 or cap < 1:
        raise ValueError("bins must be at least 2 and cap at least 1")
    n, lo, hi, kept, columns, one_d = 0, None, None, [], None, True
    for chunk in passes():  # the first pass: length, range, and the values themselves if few
        one_d = np.ndim(chunk) == 1
        if np.shape(chunk)[0] == 0:
            continue
        keys = _keys(np.asarray(chunk, dtype=np.float64))
        keys = keys.reshape(keys.shape[0], -1)
        if not np.isfinite(chunk).all():
            raise ValueError("order_statistics: the stream holds a value that is not finite")
        columns = keys.shape[1]
        lo = keys.min(axis=0) if lo is None else np.minimum(lo, keys.min(axis=0))
        hi = keys.max(axis=0) if hi is None else np.maximum(hi, keys.max(axis=0))
        n += keys.shape[0]
        if kept is not None:
            kept = kept + [keys] if n <= cap else None
    if n == 0:
        raise ValueError("order_statistics of an empty stream")
    wanted = [r % n if -n <= r < n else None for r in ranks]
    if None in wanted:
        raise IndexError(f"ranks {list(ranks)} outside a stream of {n}")
    if kept is not None:
        keys = np.sort(np.concatenate(kept), axis=0)
        values = np.array([[_value(int(keys[r, c])) for c in range(columns)] for r in wanted])
        return (values[:, 0] if one_d else values), n
    searches = [[_Rank(r, int(lo[c]), int(hi[c]), n) for c in range(columns)] for r in wanted]
    flat = [s for row in searches for s in row]
    while any(s.value is None for s in flat):
        open_ = [(s, c) for row in searches for c, s in enumerate(row) if s.value is None]
        for s, _ in open_:
            s.start_pass(bins, cap)
        for chunk in passes():
            if np.shape(chunk)[0] == 0:
                continue
            keys = _keys(np.asarray(chunk, dtype=np.float64))
            keys = keys.reshape(keys.shape[0], -1)
            for s, c in open_:
                s.feed(keys[:, c])
        for s, _ in open_:
            s.end_pass()
    values = np.array([[s.value for s in row] for row in searches])
    return (values[:, 0] if one_d else values), n


def median(passes: Passes, n: int | None = None, **kw) -> tuple[np.ndarray, int]:
    """(np.median(stream, axis=0), n), bit for bit: the middle value, or the mean of the two.
    n: the stream's length when known (else a pass counts it)."""
    n = count(passes) if n is None else n
    if n == 0:
        raise ValueError("the median of an empty stream")
    ranks = [n // 2] if n % 2 else [n // 2 - 1, n // 2]
    values, _ = order_statistics(passes, ranks, **kw)
    return (values[0] if n % 2 else (values[0] + values[1]) / 2.0), n


def percentile(passes: Passes, q: float, n: int | None = None, **kw) -> tuple[np.ndarray, int]:
    """(np.percentile(stream, q, axis=0), n) with numpy's default (linear) method, bit for bit:
    numpy 2's virtual index (n - 1) q / 100 and its two-sided interpolation (_lerp)."""
    n = count(passes) if n is None else n
    if n == 0:
        raise ValueError("a percentile of an empty stream")
    virtual = (n - 1) * np.true_divide(q, 100)
    previous = float(np.floor(virtual))
    if virtual >= n - 1:
        below = above = n - 1
    elif virtual < 0:
        below = above = 0
    else:
        below, above = int(previous), int(previous) + 1
    gamma = virtual - previous
    values, _ = order_statistics(passes, [below, above], **kw)
    a, b = values[0], values[1]
    diff = b - a
    return (b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma), n


def count(passes: Passes) -> int:
    """The stream's length (one pass)."""
    return sum(int(np.shape(chunk)[0]) for chunk in passes())
