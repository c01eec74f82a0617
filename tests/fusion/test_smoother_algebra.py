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


def test_wrap_is_the_modulo_bit_for_bit():
    """`_wrap` skips the modulo where a + pi is in [0, 2 pi): the same number as the modulo form,
    on the interval's ends, signed zeros, one ulp either side of them, far out and non-finite."""
    wrap = _source(smoother._wrap)
    rng = np.random.default_rng(3)
    pi = np.pi
    edges = [-pi, pi, 0.0, -0.0, 2 * pi, -2 * pi, 3 * pi, 1e300, -1e300, np.inf, -np.inf, np.nan]
    near = [np.nextafter(e, d) for e in (-pi, pi, 0.0) for d in (-np.inf, np.inf)]
    values = np.concatenate([edges, near, rng.uniform(-10.0, 10.0, 2000), rng.uniform(-pi, pi, 2000)])
    got = np.array([wrap(float(a)) for a in values])
    want = np.array([(float(a) + np.pi) % (2.0 * np.pi) - np.pi for a in values])
    assert np.array_equal(got, want, equal_nan=True)
    assert np.array_equal(np.signbit(got), np.signbit(want))
    assert np.abs(got[np.isfinite(got)]).max() <= pi


def test_unpack_along_r_is_the_unpack_then_the_sum_bit_for_bit():
    """`_unpack_along_r` in one pass: each element as `unpack_upper` then `pf[i, j] += c r[i] r[j]`."""
    from fusion.attitude import unpack_upper

    fused = _source(smoother._unpack_along_r)
    unpack = _source(unpack_upper)
    rng = np.random.default_rng(5)
    for _ in range(200):
        p = _spd(rng, 1e6) * rng.uniform(1e-8, 1.0)
        packed = p[np.triu_indices(6)]
        r = rng.normal(size=3)
        r /= np.linalg.norm(r)
        want = np.empty((6, 6))
        unpack(packed, want)
        c_want = want[0, 0] + want[1, 1] + want[2, 2] + 1e-12
        for i in range(3):
            for j in range(3):
                want[i, j] += c_want * r[i] * r[j]
        pf, pa = np.empty((6, 6)), np.empty((6, 6))
        c = fused(packed, r, pf, pa)
        assert c == c_want
        assert np.array_equal(pf, want) and np.array_equal(pa, want)
