"""The RTS smoother's 5x5 algebra (fusion.smoother): the Cholesky solve that forms the gain, the
weighted sums of rows and the unpacking of what `forward` stores, checked on their Python source (the
compiled code runs the same source: tests/fusion/test_fallback.py; calling the compiled helpers here
would add signatures that tests/fusion/test_jit_cache.py forbids after warm_up)."""

import numpy as np

from fusion import smoother


def _source(fn):
    return getattr(fn, "py_func", fn)


def _spd(rng: np.random.Generator, condition: float) -> np.ndarray:
    """A symmetric positive definite 5x5 of about the given condition number."""
    q, _ = np.linalg.qr(rng.normal(size=(5, 5)))
    return (q * np.geomspace(1.0, 1.0 / condition, 5)) @ q.T


def test_cholesky_solve_matches_numpy_on_badly_conditioned_covariances():
    rng = np.random.default_rng(7)
    solve = _source(smoother._chol_solve5)
    for condition in (1.0, 1e4, 1e8, 1e12):
        for _ in range(20):
            a = _spd(rng, condition)
            b = rng.normal(size=(5, 5))
            want = np.linalg.solve(a, b)
            out, inv = np.empty((5, 5)), np.empty(5)
            solve(a.copy(), b, out, inv)
            # backward stable: the residual is at rounding level of |A| |x|; the solution is as
            # close to numpy's as the condition number lets any solve be
            assert np.max(np.abs(a @ out - b)) <= 1e-13 * np.linalg.norm(a, 2) * np.max(np.abs(out))
            assert np.max(np.abs(out - want)) <= 1e-13 * condition * np.max(np.abs(want))


def test_weighted_rows_is_w_transposed_times_rows():
    rng = np.random.default_rng(11)
    weighted = _source(smoother._weighted_rows)
    for _ in range(200):
        w = rng.normal(size=5) * 10.0 ** rng.integers(-8, 8, size=5)
        rows = rng.normal(size=(5, 5)) * 10.0 ** rng.integers(-8, 8, size=(5, 5))
        out = np.empty(5)
        weighted(w, rows, out)
        want = w @ rows
        assert np.all(np.abs(out - want) <= 1e-15 * (np.abs(w) @ np.abs(rows)))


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


def test_the_stored_covariance_and_basis_unpack_to_what_was_stored():
    """`store_tangent` (forward) then `_unpack_stored` (the smoother): P and the basis exactly."""
    from fusion.attitude import store_tangent

    store = _source(store_tangent)
    unpack = _source(smoother._unpack_stored)
    rng = np.random.default_rng(5)
    for _ in range(50):
        p = _spd(rng, 1e6) * rng.uniform(1e-8, 1.0)
        p = 0.5 * (p + p.T)  # exactly symmetric, as the filter keeps P
        e = rng.normal(size=(2, 3))
        packed = np.full(21, np.nan)
        store(e, p, packed)
        assert np.isfinite(packed).all()
        pf, pa, e_out = np.empty((5, 5)), np.empty((5, 5)), np.empty((2, 3))
        unpack(packed, pf, pa, e_out)
        assert np.array_equal(pf, p) and np.array_equal(pa, p) and np.array_equal(e_out, e)
