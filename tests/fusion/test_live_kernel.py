"""fusion.live_kernel.counts_to_si gives `Calibration.apply_counts`'s numbers: identity and a full
calibration (cross-axis J, offsets, g-sensitivity, the redundant X channel agreeing, disagreeing
and saturated), magnetometer overflow, the ADC's whole range."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fusion.calibration import Calibration
from fusion.calibration.model import LinearCalibration, RedundantAxis
from fusion.live_kernel import LiveCounts
from ingest import hardware as hw
from ingest.records import SENSOR_DTYPE

_REPO = Path(__file__).resolve().parents[2]


def _random_records(n: int, rng) -> np.ndarray:
    s = np.zeros(n, SENSOR_DTYPE)
    for name in ("gyro_x", "gyro_y", "gyro_z"):
        s[name] = rng.integers(-2048, 2048, n)
    for name in ("acc_x", "acc_y", "acc_z", "acc_x2"):
        s[name] = rng.integers(-hw.ACC_COUNT_LIMIT - 5, hw.ACC_COUNT_LIMIT + 5, n)
    s["acc_x2"][: n // 2] = s["acc_x"][: n // 2] + rng.integers(-3, 4, n // 2)  # agreeing half
    s["acc_x"][::7] = hw.ACC_COUNT_LIMIT  # saturated primary X
    s["acc_x2"][::11] = -hw.ACC_COUNT_LIMIT  # saturated redundant X
    for name in ("mag_x", "mag_y", "mag_z"):
        s[name] = rng.integers(-2048, 2048, n)
    s["mag_y"][::5] = hw.MAG_OVERFLOW
    s["baro_adc"] = rng.integers(0, 65536, n)
    s["diff_adc"] = rng.integers(0, 65536, n)
    s["board_temp"] = rng.integers(-800, 1600, n)
    return s


def _full_calibration() -> Calibration:
    rng = np.random.default_rng(3)
    jitter = lambda: np.eye(3) + rng.normal(0, 0.02, (3, 3))  # noqa: E731
    return Calibration(
        board_serial=5,
        acc=LinearCalibration(J=jitter(), E=rng.normal(0, 0.1, 3)),
        gyro=LinearCalibration(J=jitter(), E=rng.normal(0, 0.01, 3)),
        gyro_g_sens=rng.normal(0, 1e-3, (3, 3)),
        mag=LinearCalibration(J=jitter(), E=rng.normal(0, 5.0, 3)),
        acc_x2=RedundantAxis(p=np.array([0.98, 0.02, -0.01]), b=0.05, weight=0.4, tolerance_mps2=0.3),
        diff_pressure_offset_pa=3.5,
    )


@pytest.mark.parametrize("calibration", [Calibration.identity(5), _full_calibration()], ids=["identity", "full"])
def test_compiled_conversion_equals_apply_counts(calibration):
    records = _random_records(4000, np.random.default_rng(2))
    want = calibration.apply_counts(records)
    got = LiveCounts(calibration).convert(records)
    for key, value in got.items():
        np.testing.assert_allclose(value, want[key], rtol=1e-12, atol=1e-12, err_msg=key)
        assert np.array_equal(np.isnan(value), np.isnan(want[key])), key


def test_one_record_and_an_empty_batch():
    records = _random_records(3, np.random.default_rng(4))
    counts = LiveCounts(_full_calibration())
    assert counts.convert(records[:0])["gyro_rps"].shape == (0, 3)
    one = counts.convert(records[1:2])
    np.testing.assert_allclose(one["acc_mps2"], _full_calibration().apply_counts(records[1:2])["acc_mps2"], rtol=1e-12)


def test_the_plain_python_run_gives_the_same_numbers():
    """MREC_NO_NUMBA=1 runs counts_to_si uncompiled (fusion.jit): the same numbers, not an error."""
    import subprocess
    import sys

    code = (
        "import numpy as np, sys; sys.path.insert(0, 'tests/fusion');"
        "import test_live_kernel as T; from fusion.live_kernel import LiveCounts;"
        "rec = T._random_records(50, np.random.default_rng(2)); cal = T._full_calibration();"
        "got, want = LiveCounts(cal).convert(rec), cal.apply_counts(rec);"
        "[np.testing.assert_allclose(v, want[k], rtol=1e-12, atol=1e-12) for k, v in got.items()]"
    )
    env = {**__import__("os").environ, "MREC_NO_NUMBA": "1"}
    done = subprocess.run([sys.executable, "-c", code], env=env, cwd=_REPO, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
