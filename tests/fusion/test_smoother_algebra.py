"""The RTS smoother's 6x6 algebra (fusion.smoother): the Cholesky solve that forms the gain and
the weighted sums of rows that replaced the running sums, checked on their Python source (the
compiled code runs the same source: tests/fusion/test_fallback.py; calling the compiled helpers here
would add signatures that tests/fusion/test_jit_cache.py forbids after warm_up)."""

import numpy as np

from fusion import smoother


def _source(fn):
    return getattr(fn, "py_func", fn)


def _spd(rng: np.random.Generator, condition: float) -> np.ndarray:
    """A symmetric positive definite 6x6 of about the given condition number."""
    q, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    return (q * np.geomspace(1.0, 1.0 / condition, 6)) @ q.T


def test_cholesky_solve_matches_numpy_on_badly_conditioned_covariances():
    rng = np.random.default_rng(7)
    solve = _source(smoother._chol_solve6)
    for condition in (1.0, 1e4, 1e8, 1e12):
        for _ in range(20):
            a = _spd(rng, condition)
            b = rng.normal(size=(6, 6))
            want = np.linalg.solve(a, b)
            out, inv = np.empty((6, 6)), np.empty(6)
            solve(a.copy(), b, out, inv)
            # backward stable: the residual is at rounding level of |A| |x|; the solution is as
            # close to numpy's as the condition number lets any solve be
            assert np.max(np.abs(a @ out - b)) <= 1e-13 * np.linalg.norm(a, 2) * np.max(np.abs(out))
            assert np.max(np.abs(out - want)) <= 1e-13 * condition * np.max(np.abs(want))


def test_weighted_rows_is_the_running_sum_bit_for_bit():
    """The six independent sums add the same terms in the same order as `s = 0; s += w[q] rows[q, j]`."""
    rng = np.random.default_rng(11)
    weighted = _source(smoother._weighted_rows)
    for _ in range(200):
        w = rng.normal(size=6) * 10.0 ** rng.integers(-8, 8, size=6)
        rows = rng.normal(size=(6, 6)) * 10.0 ** rng.integers(-8, 8, size=(6, 6))
        out = np.empty(6)
        weighted(*w, rows, out)
        for j in range(6):
            s = 0.0
            for q in range(6):
                s += float(w[q]) * float(rows[q, j])
            assert out[j] == s
