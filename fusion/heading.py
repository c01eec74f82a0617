"""Heading: tilt-compensated magnetic north, true north through the declination, disturbances.

The heading filter keeps n, the north direction in body axes (first column of R, eq. 4),
propagated by the same gyro rotation as r and kept orthogonal to it. A magnetometer sample
gives a measured north: its part orthogonal to r (tilt compensation), turned about r by the
declination from magnetic to true north. The field's norm and dip against a reference
(the World Magnetic Model through fusion.geomag, or the field learnt from undisturbed
samples) detect disturbances; the filter then rides on the gyros and its heading variance
grows until the field is trustworthy again, or the GPS course over ground carries it
(fusion.attitude._course_update; `course_rows` gives the filter that input).
"""

from __future__ import annotations

import math

import numpy as np

from fusion.ekf_model import SERIES_TH2_MAX, sinc_series, unit_factor, versine_series
from fusion.jit import jit


@jit(inline=True)
def rotate_about(v, axis, angle, out):
    """out = v turned by angle about the unit axis (right hand; about up = from north toward west).

    A small angle (the heading filter's correction every sample) takes its sine and 1 - cosine
    from their series (fusion.ekf_model): no sine or cosine call, and no cancellation in 1 - cos.
    """
    a2 = angle * angle
    if a2 <= SERIES_TH2_MAX:
        s = angle * sinc_series(a2)
        omc = a2 * versine_series(a2)
        c = 1.0 - omc
    else:
        c = math.cos(angle)
        s = math.sin(angle)
        omc = 1.0 - c
    d = v[0] * axis[0] + v[1] * axis[1] + v[2] * axis[2]
    x0 = axis[1] * v[2] - axis[2] * v[1]
    x1 = axis[2] * v[0] - axis[0] * v[2]
    x2 = axis[0] * v[1] - axis[1] * v[0]
    out[0] = v[0] * c + x0 * s + axis[0] * d * omc
    out[1] = v[1] * c + x1 * s + axis[1] * d * omc
    out[2] = v[2] * c + x2 * s + axis[2] * d * omc


@jit(inline=True)
def orthonormalise(n, r):
    """Make n unit length and orthogonal to r (Gram-Schmidt); False if n is along r."""
    d = n[0] * r[0] + n[1] * r[1] + n[2] * r[2]
    n[0] -= d * r[0]
    n[1] -= d * r[1]
    n[2] -= d * r[2]
    nn2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2]
    if nn2 < 1e-18:
        return False
    f = unit_factor(nn2)
    n[0] *= f
    n[1] *= f
    n[2] *= f
    return True


@jit(inline=True)
def field_norm_dip(m, r):
    """|m| (uT), dip angle (rad, positive when the field points below the horizon) and sin(dip)."""
    mn = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    if mn <= 0.0:
        return 0.0, 0.0, 0.0
    x = min(1.0, max(-1.0, -(m[0] * r[0] + m[1] * r[1] + m[2] * r[2]) / mn))
    return mn, math.asin(x), x


@jit(inline=True)
def measured_north(m, r, cos_decl, sin_decl, out):
    """Unit true-north direction in body axes from a field sample; False if the field is near vertical."""
    d = m[0] * r[0] + m[1] * r[1] + m[2] * r[2]
    h0 = m[0] - d * r[0]
    h1 = m[1] - d * r[1]
    h2 = m[2] - d * r[2]
    hn = math.sqrt(h0 * h0 + h1 * h1 + h2 * h2)
    mn = math.sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2])
    if hn < 0.05 * mn or hn <= 0.0:
        return False
    inv = 1.0 / hn
    v0, v1, v2 = h0 * inv, h1 * inv, h2 * inv
    # magnetic north lies east of true north by the declination: turn back toward west, about up
    c = cos_decl
    s = sin_decl
    out[0] = v0 * c + (r[1] * v2 - r[2] * v1) * s
    out[1] = v1 * c + (r[2] * v0 - r[0] * v2) * s
    out[2] = v2 * c + (r[0] * v1 - r[1] * v0) * s
    return True


@jit(inline=True)
def heading_innovation(n_pred, n_meas, r):
    """Signed angle (rad) from the predicted to the measured north, about r."""
    c0 = n_pred[1] * n_meas[2] - n_pred[2] * n_meas[1]
    c1 = n_pred[2] * n_meas[0] - n_pred[0] * n_meas[2]
    c2 = n_pred[0] * n_meas[1] - n_pred[1] * n_meas[0]
    s = c0 * r[0] + c1 * r[1] + c2 * r[2]
    c = n_pred[0] * n_meas[0] + n_pred[1] * n_meas[1] + n_pred[2] * n_meas[2]
    return math.atan2(s, c)


def course_rows(
    course_deg: np.ndarray | None,
    speed_mps: np.ndarray | None,
    lat_deg: np.ndarray | None,
    lon_deg: np.ndarray | None,
    n: int,
) -> np.ndarray | None:
    """The filter's course input (N,2): the course over ground (clockwise from true north, rad) and
    the ground speed (m/s) at each fix, NaN elsewhere; None without any.

    A fix is a row with a position: without one a receiver's course is not valid (NMEA status V),
    whatever number stands in its field. The filter checks the speed and that it is on the ground.
    """
    if course_deg is None or speed_mps is None or lat_deg is None or lon_deg is None:
        return None
    c = np.asarray(course_deg, dtype=np.float64).reshape(n)
    v = np.asarray(speed_mps, dtype=np.float64).reshape(n)
    fix = np.isfinite(np.asarray(lat_deg, dtype=np.float64)) & np.isfinite(np.asarray(lon_deg, dtype=np.float64))
    ok = fix & np.isfinite(c) & np.isfinite(v)
    if not ok.any():
        return None
    out = np.full((n, 2), np.nan)
    out[ok, 0] = np.deg2rad(c[ok])
    out[ok, 1] = v[ok]
    return out
