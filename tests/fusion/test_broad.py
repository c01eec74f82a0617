"""One real BROAD trial (optical reference) through the filter: far better than gyro integration."""

import sys

import numpy as np
import pytest
from realdata import real

TRIAL_NAME = "broad/02_undisturbed_slow_rotation_B.npz"


@pytest.fixture(scope="module")
def trial():
    trial_path = real(TRIAL_NAME)
    sys.path.insert(0, str(trial_path.parent))
    import broad_utils

    z = np.load(trial_path)
    return broad_utils, {k: z[k] for k in z.files}


def _tilt_rmse(bu, z, est):
    from fusion.euler import quat_sensor_to_enu

    q = quat_sensor_to_enu(est.r, est.psi_rad)
    return bu.calculateRMSE(q, z["ref_quat"], z["movement"].astype(bool))["inclination_rmse_deg"]


def test_trial_02_tilt_forward_and_smoothed(trial):
    from fusion.estimation import estimate

    bu, z = trial
    fwd = _tilt_rmse(bu, z, estimate(z["t"], z["gyr"], z["acc"], z["mag"], smooth_pass=False))
    smo = _tilt_rmse(bu, z, estimate(z["t"], z["gyr"], z["acc"], z["mag"], smooth_pass=True))
    # measured 0.44 forward / 0.36 smoothed (docs/benchmarks/fusion.md); gyro integration alone: several degrees
    assert fwd < 0.8
    assert smo < 0.6
    assert smo <= fwd


def test_trial_02_gyro_integration_alone_is_much_worse(trial):
    from fusion.attitude import FilterParams
    from fusion.estimation import estimate

    bu, z = trial
    # the paper's "regular measuring device": gyros only, started right (the accelerometer is not used)
    acc = z["acc"].copy()
    params = FilterParams(acc_gate_g=-1.0, rest_gyro_rps=0.0, use_mag=0.0)
    est = estimate(z["t"], z["gyr"], acc, params=params, smooth_pass=False)
    assert _tilt_rmse(bu, z, est) > 3.0


@pytest.mark.parametrize("name", ["21_undisturbed_fast_combined.npz", "28_disturbed_stationary_magnet_A.npz"])
def test_second_order_average_is_closer_to_the_reference(name):
    """The batch's second-order Butterworth average (as offline VQF's) against the first-order one
    it replaced, on the two trials where that one was furthest behind offline VQF (docs/benchmarks/
    fusion.md, "The batch path's average": 0.955 -> 0.949 and 0.820 -> 0.804 deg). No constant was
    fitted: both run the default 3 s, chosen held out in every fold."""
    from dataclasses import replace

    from fusion.attitude import FilterParams
    from fusion.estimation import estimate

    path = real("broad/" + name)
    sys.path.insert(0, str(path.parent))
    import broad_utils

    z = {k: v for k, v in np.load(path).items()}
    rmse = {}
    for order in (1.0, 2.0):
        params = replace(FilterParams(), smooth_lowpass_order=order)
        est = estimate(z["t"], z["gyr"], z["acc"], z["mag"], params=params, smooth_pass=True)
        rmse[order] = _tilt_rmse(broad_utils, z, est)
    assert rmse[2.0] < rmse[1.0] - 0.004, rmse


def _batch_rmse(name: str, acc_scale: float = 1.0, **overrides) -> float:
    from dataclasses import replace

    from fusion.attitude import FilterParams
    from fusion.estimation import estimate

    path = real("broad/" + name)
    sys.path.insert(0, str(path.parent))
    import broad_utils

    z = {k: v for k, v in np.load(path).items()}
    params = replace(FilterParams(), **overrides)
    est = estimate(z["t"], z["gyr"], z["acc"] * acc_scale, z["mag"], params=params, smooth_pass=True)
    return _tilt_rmse(broad_utils, z, est)


@pytest.mark.parametrize("name", ["02_undisturbed_slow_rotation_B.npz", "21_undisturbed_fast_combined.npz"])
def test_pass_two_trusts_the_average_where_the_motion_is_slow(name):
    """Pass 2 takes the zero-phase average with the motion it can carry: a small floor and a part
    that grows with the turn rate (`smooth_motion_*`, chosen held out in 9 of 10 folds:
    docs/benchmarks/fusion.md, "Pass 2's trust in the average"), not the live filter's 0.01 g
    everywhere, which held on to the gyro for tens of seconds in slow motion (measured 0.324 ->
    0.315 on 02, 0.949 -> 0.939 on 21)."""
    before = _batch_rmse(name, smooth_motion_acc_g=0.01, smooth_motion_lever_m=0.0)
    after = _batch_rmse(name)
    assert after < before - 0.005, (before, after)


def test_a_scale_error_the_axes_share_is_not_motion():
    """Trial 26 reads 1.005 g at rest. The batch divides the average by the force's norm at rest, so
    a further common scale error of 2 % leaves its tilt where it was (it only lengthens the
    vector; without the division pass 2's motion envelope took the excess norm for motion)."""
    from fusion.estimation import rest_norm_g, rest_sums

    z = np.load(real("broad/26_disturbed_phone_vibration_A.npz"))
    rest = np.linalg.norm(z["gyr"], axis=1) < np.radians(0.5)  # quiet samples, as a check of the figure
    assert abs(np.median(np.linalg.norm(z["acc"][rest], axis=1)) / 9.80665 - 1.005) < 0.002
    flags = np.where(rest, 1, 0)
    assert abs(rest_norm_g(*rest_sums(z["acc"] / 9.80665, flags)) - 1.005) < 0.002
    name = "26_disturbed_phone_vibration_A.npz"
    assert abs(_batch_rmse(name, acc_scale=1.02) - _batch_rmse(name)) < 0.002
