"""The live path's counts -> calibrated SI conversion as one compiled call per batch.

`Calibration.apply_counts` does the same over numpy arrays: for a batch of one or two records its
cost is numpy's per-call overhead (five `np.stack` of structured fields, a dozen small
operations: some 150 µs a call on this machine), not arithmetic. `LiveCounts` holds a board's
calibration flattened into arrays once, and `counts_to_si` converts a batch record by record in a
single compiled loop. Same formulas as `ingest.hardware` (its constants) and
`fusion.calibration.model` (J x + E, the gyro's g-sensitivity, the redundant X channel folded in
where the two agree, the other alone where one is saturated, the pitot's bench zero); the two agree
to 1e-12 (tests/fusion/test_live_kernel.py).
"""

from __future__ import annotations

import math

import numpy as np

from fusion.calibration import Calibration
from fusion.jit import NUMBA_ENABLED, jit
from ingest import hardware as hw

_GYRO_RPS_PER_LSB = hw.GYRO_DPS_PER_LSB
_ACC_MPS2_PER_LSB = hw.ACC_MG_PER_LSB * 1e-3 * hw.G0_MPS2
_MAG_UT_PER_LSB = hw.MAG_UT_PER_GAUSS / hw.MAG_COUNTS_PER_GAUSS
_DEG_TO_RAD = math.pi / 180.0


@jit
def counts_to_si(rec, cal, x2_on, gyro_rps, acc_mps2, mag_ut, pressure_pa, diff_pressure_pa, temp_c):
    """SENSOR_DTYPE records `rec` -> the output arrays, calibrated by `cal` (LiveCounts.params).

    cal rows: 0-2 acc J, 3 acc E, 4-6 gyro J, 7 gyro E, 8-10 gyro g-sensitivity, 11-13 mag J,
    14 mag E, 15 (x2 p_x, p_y, p_z), 16 (x2 b, weight, tolerance), 17 (diff offset, any g-sens, 0).
    """
    lim = hw.ACC_COUNT_LIMIT
    for k in range(rec.shape[0]):
        r = rec[k]
        r0 = r.acc_x * _ACC_MPS2_PER_LSB
        r1 = r.acc_y * _ACC_MPS2_PER_LSB
        r2 = r.acc_z * _ACC_MPS2_PER_LSB
        a0 = r0 * cal[0, 0] + r1 * cal[0, 1] + r2 * cal[0, 2] + cal[3, 0]
        a1 = r0 * cal[1, 0] + r1 * cal[1, 1] + r2 * cal[1, 2] + cal[3, 1]
        a2 = r0 * cal[2, 0] + r1 * cal[2, 1] + r2 * cal[2, 2] + cal[3, 2]
        if x2_on:
            x_from_x2 = (r.acc_x2 * _ACC_MPS2_PER_LSB - cal[16, 0] - cal[15, 1] * a1 - cal[15, 2] * a2) / cal[15, 0]
            sat_x = abs(np.int32(r.acc_x)) >= lim
            ok2 = math.isfinite(x_from_x2) and not abs(np.int32(r.acc_x2)) >= lim
            if ok2 and abs(x_from_x2 - a0) <= cal[16, 2] and not sat_x:
                a0 = (1.0 - cal[16, 1]) * a0 + cal[16, 1] * x_from_x2
            elif ok2 and sat_x:
                a0 = x_from_x2
        w0 = r.gyro_x * _GYRO_RPS_PER_LSB * _DEG_TO_RAD
        w1 = r.gyro_y * _GYRO_RPS_PER_LSB * _DEG_TO_RAD
        w2 = r.gyro_z * _GYRO_RPS_PER_LSB * _DEG_TO_RAD
        if cal[17, 1] != 0.0:
            w0 -= a0 * cal[8, 0] + a1 * cal[8, 1] + a2 * cal[8, 2]
            w1 -= a0 * cal[9, 0] + a1 * cal[9, 1] + a2 * cal[9, 2]
            w2 -= a0 * cal[10, 0] + a1 * cal[10, 1] + a2 * cal[10, 2]
        for i in range(3):
            gyro_rps[k, i] = w0 * cal[4 + i, 0] + w1 * cal[4 + i, 1] + w2 * cal[4 + i, 2] + cal[7, i]
        acc_mps2[k, 0], acc_mps2[k, 1], acc_mps2[k, 2] = a0, a1, a2
        m0 = math.nan if r.mag_x == hw.MAG_OVERFLOW else r.mag_x * _MAG_UT_PER_LSB
        m1 = math.nan if r.mag_y == hw.MAG_OVERFLOW else r.mag_y * _MAG_UT_PER_LSB
        m2 = math.nan if r.mag_z == hw.MAG_OVERFLOW else r.mag_z * _MAG_UT_PER_LSB
        for i in range(3):
            mag_ut[k, i] = m0 * cal[11 + i, 0] + m1 * cal[11 + i, 1] + m2 * cal[11 + i, 2] + cal[14, i]
        pressure_pa[k] = (r.baro_adc / hw.ADC_FULL_SCALE + hw.BARO_OFFSET) / hw.BARO_K_PER_KPA * 1000.0
        dp = (r.diff_adc / hw.ADC_FULL_SCALE - hw.DIFF_ZERO_FRACTION) / hw.DIFF_SPAN_FRACTION * hw.DIFF_FULL_SCALE_PA
        diff_pressure_pa[k] = dp - cal[17, 0]
        temp_c[k] = r.board_temp * hw.BOARD_TEMP_C_PER_LSB


class LiveCounts:
    """One board's calibration as the compiled conversion's parameter block."""

    def __init__(self, calibration: Calibration):
        c = calibration
        prm = np.zeros((18, 3))
        prm[0:3], prm[3] = c.acc.J, c.acc.E
        prm[4:7], prm[7] = c.gyro.J, c.gyro.E
        prm[8:11] = c.gyro_g_sens
        prm[11:14], prm[14] = c.mag.J, c.mag.E
        self.x2_on = c.acc_x2.calibrated
        if self.x2_on:
            prm[15] = c.acc_x2.p
            prm[16] = (c.acc_x2.b, c.acc_x2.weight, c.acc_x2.tolerance_mps2)
        prm[17, 0] = c.diff_pressure_offset_pa
        prm[17, 1] = 1.0 if np.any(c.gyro_g_sens) else 0.0
        self.params = prm

    def convert(self, records: np.ndarray) -> dict[str, np.ndarray]:
        """The keys of `Calibration.apply_counts` the live path reads, for a batch of records."""
        n = records.shape[0]
        out = {
            "gyro_rps": np.empty((n, 3)),
            "acc_mps2": np.empty((n, 3)),
            "mag_ut": np.empty((n, 3)),
            "pressure_pa": np.empty(n),
            "diff_pressure_pa": np.empty(n),
            "temp_c": np.empty(n),
        }
        rec = np.ascontiguousarray(records)
        if not NUMBA_ENABLED:  # the plain-Python run reads fields as attributes, as numba does
            rec = rec.view(np.recarray)
        counts_to_si(
            rec,
            self.params,
            self.x2_on,
            out["gyro_rps"],
            out["acc_mps2"],
            out["mag_ut"],
            out["pressure_pa"],
            out["diff_pressure_pa"],
            out["temp_c"],
        )
        return out
