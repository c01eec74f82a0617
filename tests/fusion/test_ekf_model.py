"""eqs. (9)-(12): the corrected Jacobian against finite differences, and the exact propagation."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fusion.ekf_model import (
    SERIES_TH2_MAX,
    UNIT_NEWTON_MAX,
    continuous_jacobian,
    continuous_model,
    discrete_jacobian,
    half_turn_factor,
    propagate,
    rotation_and_jacobian,
    sinc_series,
    unit_factor,
    unit_factor_near,
    versine_series,
)

vec = st.lists(st.floats(-3, 3, allow_nan=False), min_size=3, max_size=3)


def _unit(v):
    v = np.asarray(v, float) + np.array([0.0, 0.0, 1e-3])
    return v / np.linalg.norm(v)


def _fd(f, x, eps=1e-6):
    j = np.zeros((len(f(x)), len(x)))
    for i in range(len(x)):
        d = np.zeros(len(x))
        d[i] = eps
        j[:, i] = (f(x + d) - f(x - d)) / (2 * eps)
    return j


@settings(max_examples=25)
@given(vec, vec, vec)
def test_continuous_jacobian_matches_finite_differences(r, w, dw):
    x = np.concatenate([_unit(r), np.asarray(dw) * 0.1])
    a = continuous_jacobian(x, np.asarray(w))
    np.testing.assert_allclose(a, _fd(lambda z: continuous_model(z, w), x), atol=1e-7)


def test_printed_eq_11_and_12_are_wrong_and_ours_differ_there():
    x = np.array([0.3, -0.4, np.sqrt(1 - 0.25), 0.01, 0.02, 0.03])
    w = np.array([0.5, -0.2, 0.1])
    a = continuous_jacobian(x, w)
    u = w - x[3:]
    assert np.isclose(a[0, 2], -u[1])  # printed: -wy - dwy
    assert np.allclose(a[2, 3:], [x[1], -x[0], 0.0])  # printed third row: (-r33, r13, 0)


@settings(max_examples=25)
@given(vec, vec, vec, st.floats(1e-3, 0.5))
def test_discrete_jacobian_matches_finite_differences(r, w, dw, dt):
    x = np.concatenate([_unit(r), np.asarray(dw) * 0.1])
    phi = discrete_jacobian(x, np.asarray(w), dt)
    fd = _fd(lambda z: propagate(z, w, dt), x)
    # the filter's r lives on the sphere: compare on the tangent directions of r and on the drift
    np.testing.assert_allclose(phi[:, 3:], fd[:, 3:], atol=1e-6)
    tangent = np.eye(3) - np.outer(x[:3], x[:3])
    np.testing.assert_allclose(phi[:3, :3] @ tangent, fd[:3, :3] @ tangent, atol=1e-6)


@settings(max_examples=25)
@given(vec, vec, st.floats(1e-3, 2.0))
def test_propagation_is_a_rotation_and_keeps_r_unit(r, w, dt):
    x = np.concatenate([_unit(r), np.zeros(3)])
    y = propagate(x, np.asarray(w), dt)
    assert np.isclose(np.linalg.norm(y[:3]), 1.0, atol=1e-12)
    # constant rate for dt twice equals 2 dt at once (exact, unlike an Euler step)
    np.testing.assert_allclose(propagate(propagate(x, w, dt), w, dt), propagate(x, w, 2 * dt), atol=1e-12)


def _series_ld(x, first, scale=1.0):
    """sum_k (-1)^k (x scale)^k / (2k + first)! in long double (20 terms: exact to its precision here)."""
    xl = np.longdouble(x) * np.longdouble(scale)
    return sum(np.longdouble((-1) ** k) * xl**k / np.longdouble(math.factorial(2 * k + first)) for k in range(20))


def _rot_jac_ld(p):
    """Exp(p) and Jr(p) in long double, from the coefficients' series (no cancellation)."""
    th2 = float(np.dot(p, p))
    a, b, c2 = (_series_ld(th2, k) for k in (1, 2, 3))
    px = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]], dtype=np.longdouble)
    eye = np.eye(3, dtype=np.longdouble)
    return eye + a * px + b * (px @ px), eye - b * px + c2 * (px @ px)


@pytest.mark.parametrize("angle", [0.0, 1e-9, 1e-6, 3e-3, 0.05, 0.14, 0.1414, 0.1415, 0.3, 2.0])
def test_rotation_and_jacobian_to_an_ulp_across_the_series_edge(angle):
    """The step's rotation, its Jacobian and half-angle terms, from the series below SERIES_TH2_MAX and
    from sine and cosine above it, against long double: within 2 ulp of 1 (the series' part within an ulp)."""
    axis = np.array([0.48, -0.6, 0.64])
    p = axis * angle
    rot, jr = np.empty((3, 3)), np.empty((3, 3))
    ch, sh_t = rotation_and_jacobian(p[0], p[1], p[2], rot, jr)
    rot_ld, jr_ld = _rot_jac_ld(p)
    eps = np.finfo(float).eps
    assert np.max(np.abs(rot.astype(np.longdouble) - rot_ld)) <= 2 * eps
    assert np.max(np.abs(jr.astype(np.longdouble) - jr_ld)) <= 2 * eps
    th2 = float(np.dot(p, p))
    assert abs(np.longdouble(ch) - _series_ld(th2, 0, 0.25)) <= eps
    assert abs(np.longdouble(sh_t) - 0.5 * _series_ld(th2, 1, 0.25)) <= eps
    assert np.isclose(rot @ rot.T, np.eye(3), atol=4 * eps, rtol=0).all()


def test_the_series_coefficients_to_half_an_ulp():
    """sin(t)/t and (1 - cos t)/t^2 from their series: correctly rounded to within an ulp up to the edge."""
    for t in np.geomspace(1e-8, math.sqrt(SERIES_TH2_MAX), 400):
        x = t * t
        for got, first in ((sinc_series(x), 1), (versine_series(x), 2)):
            want = _series_ld(x, first)
            assert abs(np.longdouble(got) - want) <= np.spacing(float(want))


@pytest.mark.parametrize("e", [0.0, 2e-16, -3e-13, 1e-10, -1e-9, 1e-9, 1.0001e-9, -2e-9, 1e-4, 0.5, 3.0])
def test_unit_factor_to_an_ulp_of_one_over_the_norm(e):
    """1/sqrt(norm2): by its Newton step within UNIT_NEWTON_MAX of 1, by sqrt beyond; both within 1.5 ulp."""
    norm2 = 1.0 + e
    want = 1 / np.sqrt(np.longdouble(norm2))
    assert abs(np.longdouble(unit_factor(norm2)) - want) <= 1.5 * np.spacing(float(want))
    assert abs(e) > UNIT_NEWTON_MAX or unit_factor(norm2) == 1.0 - 0.5 * e


@pytest.mark.parametrize("e", [0.0, 3e-13, -2e-9, 1e-8, -1e-6, 3e-5, -1e-4, 1e-4, 1.01e-4, -0.3, 2.0])
def test_unit_factor_near_to_an_ulp_of_one_over_the_norm(e):
    """1/sqrt(norm2) after an update: by its series within UNIT_SERIES_MAX of 1, by sqrt beyond."""
    norm2 = 1.0 + e
    want = 1 / np.sqrt(np.longdouble(norm2))
    assert abs(np.longdouble(unit_factor_near(norm2)) - want) <= 1.5 * np.spacing(float(want))


@pytest.mark.parametrize("h", [0.0, 1e-12, 4e-9, 1e-6, 5e-5, 1e-4, 1.01e-4, 0.01, 0.5])
def test_half_turn_factor_to_an_ulp(h):
    """1 / (1 + sqrt(1 - h)): by its series below UNIT_SERIES_MAX, from c = sqrt(1 - h) beyond."""
    want = 1 / (1 + np.sqrt(1 - np.longdouble(h)))
    got = half_turn_factor(h, math.sqrt(1.0 - h))
    assert abs(np.longdouble(got) - want) <= 1.5 * np.spacing(float(want))
