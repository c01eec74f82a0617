"""fusion.order_stats: exact order statistics of a stream read more than once, in bounded memory.
np.median and np.percentile of the whole array, bit for bit, whatever the values (ties, adjacent
floats, -0.0, a range of 600 decades) and however small the histograms and the kept values."""

from __future__ import annotations

import numpy as np
import pytest

from fusion import order_stats


def _passes(x: np.ndarray, block: int):
    return lambda: (x[i : i + block] for i in range(0, len(x), block))


def _cases():
    rng = np.random.default_rng(5)
    return {
        "normal": rng.normal(size=10_001),
        "three columns": rng.normal(size=(6_000, 3)) * np.array([1e-3, 1.0, 1e3]),
        "zeros of both signs and ones": np.concatenate([np.zeros(3_000), -np.zeros(10), np.ones(4_000)]),
        "two adjacent floats": np.concatenate([np.ones(3_000), np.full(3_000, np.nextafter(1.0, 2.0))]),
        "a huge range": rng.standard_cauchy(20_000) * 1e300,
        "tiny and negative": -np.abs(rng.normal(size=5_000)) * 1e-300,
        "few distinct": rng.integers(-3, 3, 7_777).astype(np.float64),
        "one value": np.array([2.5]),
    }


@pytest.mark.parametrize("name", list(_cases()))
@pytest.mark.parametrize(("bins", "cap"), [(2, 1), (16, 10), (4096, 100), (4096, 10**6)])
def test_median_and_percentiles_are_numpys_bit_for_bit(name, bins, cap):
    x = _cases()[name]
    got, n = order_stats.median(_passes(x, 333), bins=bins, cap=cap)
    assert n == len(x)
    np.testing.assert_array_equal(got, np.median(x, axis=0), err_msg=name)
    for q in (0, 10, 50, 97.5, 100):
        got, _ = order_stats.percentile(_passes(x, 333), q, bins=bins, cap=cap)
        np.testing.assert_array_equal(got, np.percentile(x, q, axis=0), err_msg=f"{name} q={q}")


def test_ranks_and_their_passes():
    """Any rank, counted from either end; with room for every value one pass, else a few more,
    each keeping at most `cap` values (the first counts only)."""
    x = np.random.default_rng(2).normal(size=50_000)
    ordered = np.sort(x)
    calls = []

    def passes():
        calls.append(1)
        return _passes(x, 4_096)()

    got, n = order_stats.order_statistics(passes, [0, 17, 25_000, -1], cap=100)
    np.testing.assert_array_equal(got, ordered[[0, 17, 25_000, -1]])
    assert n == 50_000 and 3 <= len(calls) <= 5
    calls.clear()
    order_stats.order_statistics(passes, [3], cap=50_000)
    assert len(calls) == 1


def test_empty_non_finite_and_out_of_range_are_refused():
    with pytest.raises(ValueError, match="empty"):
        order_stats.median(_passes(np.zeros(0), 10))
    with pytest.raises(ValueError, match="not finite"):
        order_stats.median(_passes(np.array([1.0, np.nan, 2.0]), 10))
    with pytest.raises(IndexError):
        order_stats.order_statistics(_passes(np.ones(5), 2), [5])
