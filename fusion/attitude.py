"""The attitude filter: the paper's EKF (eqs. 7-13, corrected) plus a small heading filter.

Tilt EKF: state x = [r13 r23 r33 dwx dwy dwz] (eq. 7), measurement y = a / g (eq. 8) with
C = [I 0] (eq. 13). Process model and its exact discretisation: fusion.ekf_model. r is a unit
vector, so its error has 2 degrees of freedom: the filter carries it as dtheta on the sphere's
tangent plane, r_true = unit(r + E dtheta) with E = [e1 e2] an orthonormal basis of the plane
perpendicular to r (`STATE_DTYPE.e`, e1 x e2 = r), and P is 5x5 over [dtheta (2), dw (3)]. The
basis turns with r in the time update (the tilt block of Phi is then I2) and by the smallest
rotation onto the new plane after an update moves r (`rebase_tangent`). This is the paper's
6-state filter with P projected onto the plane after every update, in fewer operations: its 6x6
P is T P T^T with T = diag(E, I3) (`embed_upper`, `covariance6`), which is what the readers of
P_rr (`tilt_rr`) see. `forward` stores P's 5x5 upper triangle and the basis for the smoother.

One sample (`_step`), stage by stage, each a small function numba inlines:
1. `_gyro_reading`: a missing gyro reading holds the last one; missing or saturated, the
   step's rotation is uncertain (F_GYRO_BAD);
2. `_time_update`, eqs. (5)-(6) and (9)-(12): r, n and the basis rotated exactly,
   P = Phi P Phi^T + Q (`predict_tangent`), the quasi-inertial frame integrated;
3. `_at_rest`, `_drift_update`: low-passed gyro and accelerometer quiet for rest_min_s, the gyro
   reads its own drift, a measurement of dw (noise = the gyro's white noise);
4. `_gps_fix`, `_standing_still`: quiet and the GPS says standing, the force is gravity alone
   (F_STILL); else `_gps_compensated`: the vehicle's own acceleration removed with GPS speed
   (fusion.acceleration);
5. `_inertial_average`: the specific force averaged where gravity is constant;
6. `_accelerometer_update`, eqs. (8) and (13): the averaged force as the measurement, motion
   de-weighted as coloured noise, gated; `_velocity_difference`: with fixes a second apart,
   gravity from the force integrated between them less their velocity change, at each fix,
   in place of the per-sample update;
7. `_north_orthogonal`, `_heading_update`: heading, a scalar filter on the north direction n
   (first column of R, eq. 4) from the magnetometer against its reference (fusion.heading);
8. `_course_update`: the GPS course over ground, on the ground and fast enough, as a heading
   measurement through the mount yaw (the board's heading less the course), filtered jointly
   with the heading: learnt where the field is trusted, carrying the heading where it is not.

`filter_step` is the one entry point per sample: the batch forward passes (`forward`,
`forward_compact`, `forward_frame`) call the same compiled `_step` and the streaming form
(fusion.stream) calls it, so both give the same numbers. The RTS smoother (fusion.smoother) works on
the tangent plane too, with the filter's `predict_tangent` and `rebase_tangent`; the 6-state
forms the tests check both against are in tests/fusion/smoother6_reference.py. fusion.estimation
runs all of it over whole arrays.

The filter's memory is one record (`STATE_DTYPE`: x of eq. (7), n, the low-passes, the field
reference, ...), the parameters another (`FilterParams.record()`), the scratch a third: numba
compiles field access by name to fixed offsets, and without numba numpy.recarray reads the same
fields, so both run the same source.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from fusion.acceleration import acc_noise_variance, lever_residual_g, motion_envelope
from fusion.ekf_model import half_turn_factor, rotation_and_jacobian, unit_factor, unit_factor_near
from fusion.heading import field_norm_dip, heading_innovation, measured_north, orthonormalise, rotate_about
from fusion.jit import jit
from ingest import hardware

G0 = 9.80665
TAN2_DIP_MAX = math.tan(1.4) ** 2  # tilt leaks into heading by tan(dip); capped near the poles
# motion is what the sensors' white noise does not explain: a 3-axis deviation beyond this many
# per-axis variances (Gaussian noise: once in 10^8 samples; at 15, the 99.8 % point, the board's
# rest timer still restarted every ~30 s at 100 Hz)
REST_NOISE_CHI2 = 40.0
# a standing force this far off gravity is motion beginning: in units of the per-axis innovation
# variance; Gaussian noise reaches 30 once in 10^6 samples, the simulated board's (quantised
# record means, drift updates moving r) reached 33 in 4000 standing samples at 100 Hz
STILL_JUMP_CHI2 = 60.0
STILL_REF_S = 5.0  # averaging time of the standing gravity the force is compared with
# the GPS velocity difference: fixes this far apart at least (closer ones, e.g. the batch's "standing"
# at every sample, say nothing the sample does not) and at most (beyond, the gyro attitude and the
# speed's direction along X are too uncertain: the per-sample update takes over)
VEL_MIN_SPAN_S = 0.5
VEL_MAX_SPAN_S = 3.0
STILL_SPEED_MPS = 0.2  # GPS speed below this is standing (a receiver's speed noise is ~0.05 m/s)

# pass 2's motion model (FilterParams.motion_model; fusion.motion_model chooses it and says why):
# the names live here, beside the parameters that validate them, so fusion.motion_model can read the
# rest detector's values from FilterParams without an import cycle
MOTION_AUTO = "auto"
MOTION_HAND_HELD = "hand-held"
MOTION_VEHICLE = "vehicle"
MOTION_MODELS = (MOTION_AUTO, MOTION_HAND_HELD, MOTION_VEHICLE)

# The filter's memory besides P, one record per filter (numba reads the fields by name; the
# MREC_NO_NUMBA fallback uses the same record through numpy.recarray). Units as named.
LOWPASS_DTYPE = np.dtype(
    [
        # first-order low-pass coefficients 1 - exp(-dt / tau) of one sample interval dt
        ("dt", "f8"),
        ("rest", "f8"),
        ("acc", "f8"),
        ("decay", "f8"),  # exp(-dt / motion_decay_s), the motion envelope's memory
        ("mag_ref", "f8"),
        ("mag_cand", "f8"),
    ]
)
STATE_DTYPE = np.dtype(
    [
        ("initialised", "f8"),  # 1 once a first specific force has set r
        ("x", "f8", (6,)),  # eq. (7): r13 r23 r33 (up in body axes, g units) and the gyro drift dw (rad/s)
        # e1, e2: an orthonormal basis of the plane perpendicular to r, e1 x e2 = r: P's tilt error
        # is dtheta on it (the error of r is E dtheta, E = [e1 e2])
        ("e", "f8", (2, 3)),
        ("tilt_moved", "f8"),  # 1 after the drift update moved r by E dtheta, before r is unit again
        ("n", "f8", (3,)),  # north in body axes (first column of R, eq. 4), kept orthogonal to r
        ("heading_var", "f8"),  # rad^2
        ("heading_set", "f8"),  # 1 once a field sample has set n
        ("r_pred", "f8", (3,)),
        ("n_pred", "f8", (3,)),  # after this sample's time update: the smoother's prior
        ("heading_var_pred", "f8"),
        ("gyro_prev", "f8", (3,)),  # last gyro reading present, rad/s: held for a missing one
        ("q_inertial", "f8", (4,)),  # gyro-only attitude, body -> quasi-inertial frame [w x y z]
        ("acc_lp1", "f8", (3,)),
        ("acc_lp2", "f8", (3,)),  # specific force (g) low-passed there, two stages
        ("motion_m2", "f8"),  # envelope of the non-gravity acceleration power, g^2
        ("acc_var", "f8"),  # R of the last accelerometer update, g^2
        ("rest_gyro", "f8", (3,)),
        ("rest_acc", "f8", (3,)),  # the rest detector's low-passed gyro (rad/s), acc (g)
        ("rest_s", "f8"),  # how long the detector has been quiet
        ("clock_s", "f8"),  # time since the first sample
        ("t_last_s", "f8"),  # time of the last sample (forward, forward_frame: a later call goes on from it)
        ("fix_t_s", "f8"),
        ("fix_speed_mps", "f8"),
        ("fix_dspeed_mps2", "f8"),  # the last GPS fix
        ("fix_speed_prev_mps", "f8"),  # speed of the fix before the last one
        ("fix_interval_s", "f8"),  # time between the last two fixes
        ("vel_force_gs", "f8", (3,)),  # integral of the specific force since the last fix, quasi-inertial frame, g*s
        ("vel_span_s", "f8"),  # how long that integral runs (0: no integral under way)
        ("vel_prev_gs", "f8", (3,)),  # the last fix's velocity in the quasi-inertial frame, in g*s (V x_hat / g)
        ("vel_update_t_s", "f8"),  # clock of the last velocity-difference update (-inf: none yet)
        ("still", "f8"),  # standing-still mode: 1 in it, 0 out
        ("still_ref", "f8", (3,)),  # standing: the gravity seen since standing began (slow average of the force, g)
        ("mag_ref_set", "f8"),
        ("mag_ref_norm_ut", "f8"),
        ("mag_ref_dip_rad", "f8"),  # learnt field reference
        ("mag_cand_norm_ut", "f8"),
        ("mag_cand_dip_rad", "f8"),  # a different field, candidate reference
        ("mag_disturbed_s", "f8"),  # how long the field has been off the reference
        ("decl_rad", "f8"),
        ("decl_cos", "f8"),
        ("decl_sin", "f8"),
        ("lp", LOWPASS_DTYPE),
        ("lp_alt", LOWPASS_DTYPE),  # coefficients of the last two sample intervals
        # the GPS course in the heading (`_course_update`): the mount yaw m = board heading less the
        # course over ground (clockwise, rad), its variance and its covariance with the heading
        ("mount_yaw_rad", "f8"),
        ("mount_yaw_var", "f8"),
        ("heading_mount_cov", "f8"),
        ("mount_yaw_set", "f8"),  # 1 once a course has set the mount yaw's prior
        ("course_rejected_n", "f8"),  # courses refused in a row (off the heading less the mount yaw)
    ]
)
# Scratch of one step (compiled code allocates nothing: callers pass it in)
WORK_DTYPE = np.dtype(
    [
        ("rot", "f8", (3, 3)),
        ("jr", "f8", (3, 3)),  # transition blocks, eq. (9)
        ("gain", "f8", (5, 6)),  # K in columns 0-2, C P in columns 3-5
        ("a_tb", "f8", (2, 3)),  # A = E'^T Phi_rb, the drift's block of Phi on the tangent plane
        ("g_tb", "f8", (2, 3)),  # A P_bb
        ("w", "f8", (3,)),
        ("u", "f8", (3,)),  # the gyro reading used, and it less the drift
        ("north_meas", "f8", (3,)),
        ("n_prev", "f8", (3,)),
    ]
)

# flags per sample
F_REST = 1
F_ACC_USED = 2
F_MAG_USED = 4
F_MAG_DISTURBED = 8
F_GPS_COMP = 16
F_GYRO_BAD = 32  # gyro missing or at its full scale: the rotation of this step is not known
F_STILL = 64  # at rest and the GPS says standing: the specific force is gravity alone
F_COURSE_USED = 128  # a GPS course over ground updated heading and mount yaw (`_course_update`)

# a course this far off the heading less the mount yaw, in units of its innovation variance, is
# refused (Gaussian: once in 1.7 million fixes); this many refused in a row, the board sits otherwise
# on its vehicle (re-mounted at a stop): the mount yaw is unknown again and learnt afresh
COURSE_GATE_CHI2 = 25.0
COURSE_REMOUNT_N = 5


# decided in Python before the kernel runs (fusion.pipeline.batch_params), not read by it
NOT_IN_RECORD = frozenset({"motion_model", "gyro_noise_from_rest"})


@dataclass(frozen=True)
class FilterParams:
    """Noise figures and physical time constants (docs/fusion.md explains each and its source)."""

    gyro_noise_density: float = math.radians(0.015)  # rad/s/sqrt(Hz): angle random walk
    gyro_bias_walk: float = math.radians(0.002)  # rad/s/sqrt(s): drift random walk
    gyro_scale_error: float = 0.01  # unmodelled scale/misalignment after calibration, fraction
    acc_noise_g: float = 0.003  # accelerometer white noise per sample, g
    motion_corr_s: float = 1.0  # correlation time of a vehicle's/hand's own acceleration
    motion_decay_s: float = 1.0  # how long evidence of motion is remembered
    innovation_weight: float = 0.0  # how much unexplained innovation counts as motion
    acc_gate_g: float = 0.2  # | |a_lp|/g - 1 | beyond this the averaged force is no tilt measurement
    tilt_init_std_rad: float = math.radians(10.0)
    bias_init_std_rps: float = math.radians(1.0)
    heading_init_std_rad: float = math.radians(180.0)
    rest_tau_s: float = 0.5  # low-pass of the rest detector (as VQF)
    rest_gyro_rps: float = math.radians(2.0)
    rest_acc_g: float = 0.5 / G0
    rest_min_s: float = 1.5
    bias_clip_rps: float = math.radians(2.0)  # a low-passed rate above this is motion, not drift
    mag_heading_noise_rad: float = math.radians(3.0)  # per-sample heading noise of the field
    mag_norm_tol: float = 0.1  # relative field-norm deviation that marks a disturbance
    mag_dip_tol_rad: float = math.radians(5.0)
    mag_ref_tau_s: float = 30.0  # learnt reference follows slow changes only
    mag_new_field_s: float = 20.0  # a different field steady this long becomes the reference
    use_mag: float = 1.0
    motion_acc_g: float = 0.01  # residual non-gravity acceleration after the low-pass, g (~ dv / tau)
    acc_lowpass_s: float = 1.5  # averaging time of the specific force in the quasi-inertial frame
    gyro_scale_corr_s: float = 1.0  # a scale error acts coherently over about this long
    acc_corr_s: float = 0.0  # correlation time of the averaged force for R (0: the averaging time)
    smooth_lowpass_s: float = 3.0  # batch: time constant of the zero-phase average (no lag, so longer)
    smooth_lowpass_order: float = 2.0  # batch: 2 second-order Butterworth (as offline VQF), 1 first-order
    gyro_range_rps: float = math.inf  # a reading at or beyond this is saturated
    acc_noise_density_g: float = 0.00018  # g/sqrt(Hz): white noise, what remains of acc_noise_g standing still
    motion_lever_m: float = (
        0.0  # the averaged force's residual motion grows with the turn rate, as on a lever this long (0: off)
    )
    # batch, pass 2: who moves the sensor (fusion.motion_model): "hand-held", "vehicle", or "auto" (chosen
    # from the recording); hand-held, the zero-phase average keeps a floor plus a lever's part (these two),
    # in a vehicle the live filter's motion_acc_g and motion_lever_m
    motion_model: str = MOTION_AUTO
    # gyro_noise_density is raised to what the gyro shows where the recording stands still, when it
    # says more: a file from unknown hardware (batch: fusion.stillness.gyro_noise_density_at_rest;
    # the forward paths: fusion.stillness.RestNoise, as the samples come)
    gyro_noise_from_rest: bool = True
    smooth_motion_acc_g: float = 0.0003  # batch, pass 2, hand-held: motion floor of the zero-phase average
    smooth_motion_lever_m: float = 0.2  # batch, pass 2, hand-held: motion_lever_m of the zero-phase average
    gps_speed_noise_mps: float = 0.1  # a fix's speed noise (receivers ~0.05); 0: no velocity difference
    # the GPS course over ground in the heading (`_course_update`, docs/fusion.md "Heading")
    use_course: float = 1.0
    course_min_speed_mps: float = 3.0  # slower, the course is noise (its error grows as 1/speed); walking is slower
    course_vel_noise_mps: float = 0.1  # a fix's horizontal velocity noise (receivers ~0.05 m/s per axis)
    course_slip_rad: float = math.radians(1.5)  # the vehicle's side slip: its course off its axis on bends
    course_latency_s: float = 0.5  # a fix's course is this much older than its sample at most (turns)
    mount_yaw_walk_rps: float = math.radians(0.02)  # the mount yaw's random walk, rad/sqrt(s): a load settling
    mount_yaw_along_x_std_rad: float = math.radians(5.0)  # no field: board X along travel, this well

    def __post_init__(self):
        if self.motion_model not in MOTION_MODELS:
            raise ValueError(f"motion_model must be one of {', '.join(MOTION_MODELS)}, not {self.motion_model!r}")

    def record(self) -> np.recarray:
        """The parameters as the compiled filter reads them: a one-element record array, field by name."""
        numeric = [f.name for f in fields(self) if f.name not in NOT_IN_RECORD]
        rec = np.zeros(1, np.dtype([(name, "f8") for name in numeric])).view(np.recarray)
        for name in numeric:
            rec[0][name] = float(getattr(self, name))
        return rec

    @classmethod
    def for_board(cls, rate_hz: float, **overrides) -> FilterParams:
        """The mrec board's parts (datasheet figures, docs/fusion.md), at its record rate.

        ADIS16100: rate noise density 0.1 deg/s/sqrt(Hz), 0.2439 deg/s LSB, whose quantisation
        (LSB^2/12 per record) adds to the density at low record rates; its drift moves with
        temperature, so a faster drift walk. ADIS16209 noise (0.17 mg/sqrt(Hz)) is far below the
        calibration residual the default acc_noise_g stands for. Pass 2's motion model is the
        vehicle's: the board is mounted in vehicles and the boxes they carry (not the recording's
        choice, `fusion.motion_model`).
        """
        rate = max(float(rate_hz), 1e-3)
        lsb = math.radians(0.2439)
        density = math.sqrt(math.radians(0.1) ** 2 + lsb * lsb / 12.0 / rate)
        values = dict(
            gyro_noise_density=density,
            gyro_bias_walk=math.radians(0.005),
            gyro_range_rps=math.radians(hardware.GYRO_RANGE_DPS),
            acc_noise_density_g=0.00017,
            # the board records vehicles and the goods they carry (its configuration says so, the
            # data need not): pass 2's vehicle model (fusion.motion_model)
            motion_model=MOTION_VEHICLE,
            gyro_noise_from_rest=False,  # the datasheet's density and the LSB's quantisation are known
        )
        values.update(overrides)
        return cls(**values)


def new_state() -> tuple[np.recarray, np.ndarray, np.recarray]:
    """A filter before its first sample: state record, covariance P (5x5, over the tilt error
    dtheta on the tangent plane and the drift: `covariance6` gives eq. (7)'s 6x6), and scratch."""
    return new_record(STATE_DTYPE), np.zeros((5, 5)), new_record(WORK_DTYPE)


def covariance6(st: np.recarray, P: np.ndarray) -> np.ndarray:
    """The 6x6 covariance of eq. (7)'s x = [r, dw] that the filter's 5x5 P stands for: T P T^T with
    T = diag(E, I3), exactly tangent to the sphere (what the 6-state filter's projection kept)."""
    out = np.zeros(21)
    embed_upper(st[0].e, P, out)
    full = np.empty((6, 6))
    unpack_upper(out, full)
    return full


def new_record(dtype: np.dtype) -> np.recarray:
    """One zeroed record: numba reads its fields by name, and so does numpy.recarray without numba."""
    return np.zeros(1, dtype).view(np.recarray)


@jit
def _step(s, P, w_in, y, mag, gps_speed, speed_is_ground, course_rad, course_mps, mref, dt, p, wk):
    """One sample, in the order of the paper's equations; returns its flags (F_*).

    filter_step's body, and what the batch loops call per sample. Compiled once, on its own: its
    stages are inlined into it, but it is not inlined into the four loops that call it, where
    numba typed and optimised the whole step four times over (a fresh compile took about four
    times the CPU; the kernel's speed is the same within 2 %, docs/benchmarks/fusion.md): one
    call per sample costs nothing measurable beside the step's body.
    """
    if s.initialised == 0.0:
        if not _init(s, P, w_in, y, p):  # eq. (7): r from the first specific force
            return 0
        dt = 0.0
    if not (dt > 0.0):
        dt = 0.0
    w = wk.w
    gyro_bad = _gyro_reading(s, w_in, p, w)
    flags = _time_update(s, P, w, dt, gyro_bad, p, wk)  # eqs. (5)-(6), (9)-(12)
    _lowpass_coefficients(s.lp, s.lp_alt, dt, p)
    rest = _at_rest(s, w, y, dt, gyro_bad, p)
    if rest:
        _drift_update(s, P, w, dt, p, wk.gain)
        flags |= F_REST
    _gps_fix(s, gps_speed)
    still = _standing_still(s, P, y, rest, dt, p)
    if still:
        flags |= F_STILL
    y0, y1, y2, compensated = _gps_compensated(s, y, w, still)
    if compensated:
        flags |= F_GPS_COMP
    # with fixes a second apart the velocity difference takes the place of the per-sample update
    by_velocity = s.clock_s - s.vel_update_t_s <= VEL_MAX_SPAN_S and not still
    if y0 == y0 and y1 == y1 and y2 == y2:
        y0, y1, y2 = _inertial_average(s, y0, y1, y2, gyro_bad or still)
        if _accelerometer_update(s, P, y0, y1, y2, s.rest_gyro, dt, still, by_velocity, p, wk.gain):  # eqs. (8), (13)
            flags |= F_ACC_USED
    if _velocity_difference(s, P, y, gps_speed, speed_is_ground, dt, gyro_bad, still, p, wk.gain):
        flags |= F_ACC_USED | F_GPS_COMP
    if s.tilt_moved != 0.0:  # the drift update moved r and no tilt update followed
        rebase_tangent(s, P)
    _north_orthogonal(s.n, s.x[0:3])
    flags |= _heading_update(s, P, mag, mref, dt, p, wk)
    if course_rad == course_rad:  # a fix's course: a call of its own, out of the per-sample path
        flags |= _course_update(s, course_rad, course_mps, speed_is_ground, dt, p, wk)
    return flags


@jit(inline=True)
def _gyro_reading(s, w_in, p, w):
    """The rate this step uses: a missing reading holds the last one, a saturated one is kept.

    Either way the step's rotation is uncertain by up to the full scale: returns True then.
    """
    gyro_bad = False
    for i in range(3):
        v = w_in[i]
        if not (v == v):
            v = s.gyro_prev[i]
            gyro_bad = True
        elif abs(v) >= p.gyro_range_rps:
            gyro_bad = True
        w[i] = v
    for i in range(3):
        s.gyro_prev[i] = w[i]
    return gyro_bad


@jit(inline=True)
def _time_update(s, P, w, dt, gyro_bad, p, wk):
    """Eqs. (5)-(6) and (9)-(12), discretised exactly: r, n and P over dt, and the quasi-inertial frame.

    The sample's rate is the rate over the interval ending at it (as digital gyros report it). An
    unknown rotation (gyro_bad) opens the tilt and heading covariance by (full scale x dt)^2.
    Returns the step's flags (F_GYRO_BAD).
    """
    flags = 0
    x = s.x
    r = x[0:3]
    u = wk.u
    for i in range(3):
        u[i] = w[i] - x[3 + i]
    if dt > 0.0:
        ch, sh_t, dph = predict_tangent(r, s.e, s.n, P, u, dt, p, wk)
        s.heading_var += dph
        if s.mount_yaw_set != 0.0:
            s.mount_yaw_var += p.mount_yaw_walk_rps * p.mount_yaw_walk_rps * dt
        _qg_integrate(s.q_inertial, u, dt, ch, sh_t)
        if gyro_bad:
            flags |= F_GYRO_BAD
            s.heading_var += open_tilt_for_unknown_rotation(P, u, dt, p)
    # the prediction, kept for the smoother's heading prior
    for i in range(3):
        s.r_pred[i] = r[i]
        s.n_pred[i] = s.n[i]
    s.heading_var_pred = s.heading_var
    s.clock_s += dt
    return flags


@jit(inline=True)
def unknown_rotation_variance(u, dt, p):
    """A step whose rotation is unknown by up to the gyro's full scale (a missing or saturated
    reading): the variance (full scale x dt)^2 by which it opens tilt and heading."""
    un = math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    span = p.gyro_range_rps if p.gyro_range_rps < 1e300 else un + 1.0
    return (span * dt) ** 2


@jit(inline=True)
def open_tilt_for_unknown_rotation(P, u, dt, p):
    """The filter's tilt covariance opened for an unknown rotation: qx I2 on dtheta (the 6-state
    form's qx (I - r r^T)). Returns qx, which the heading gets too."""
    qx = unknown_rotation_variance(u, dt, p)
    P[0, 0] += qx
    P[1, 1] += qx
    return qx


@jit(inline=True)
def _lowpass_coefficients(lp, lp_alt, dt, p):
    """First-order low-pass coefficients of this interval, recomputed only when it changes.

    The interval of t = k / rate alternates between two neighbouring doubles, so two sets are kept.
    """
    if dt != lp.dt:
        _swap_lowpass(lp, lp_alt)
    if dt != lp.dt:
        lp.dt = dt
        lp.rest = 1.0 - math.exp(-dt / p.rest_tau_s)
        lp.acc = 1.0 - math.exp(-2.0 * dt / p.acc_lowpass_s)  # two stages of tau/2: same mean lag
        lp.decay = math.exp(-dt / p.motion_decay_s) if p.motion_decay_s > 0.0 else 0.0
        lp.mag_ref = 1.0 - math.exp(-dt / p.mag_ref_tau_s)
        lp.mag_cand = 1.0 - math.exp(-dt / 2.0) if dt > 0.0 else 1.0


@jit(inline=True)
def _at_rest(s, w, y, dt, gyro_bad, p):
    """Rest detection as VQF's: low-passed gyro and accelerometer quiet and slow for rest_min_s, the
    thresholds widened by the sensors' own white noise."""
    alpha = s.lp.rest
    dg = 0.0
    da = 0.0
    glp_max = 0.0
    y_ok = y[0] == y[0] and y[1] == y[1] and y[2] == y[2]
    glp = s.rest_gyro
    alp = s.rest_acc
    for i in range(3):
        glp[i] += alpha * (w[i] - glp[i])
        dg += (w[i] - glp[i]) ** 2
        glp_max = max(glp_max, abs(glp[i]))
        if y_ok:
            alp[i] += alpha * (y[i] - alp[i])
            da += (y[i] - alp[i]) ** 2
    # motion is a deviation beyond what the sensors' own white noise explains: VQF's thresholds plus
    # REST_NOISE_CHI2 per-axis noise variances. At 100 Hz the ADIS16100 reads 1 deg/s of noise per
    # axis, which alone crossed the 2 deg/s threshold every few samples
    gyro_allow = REST_NOISE_CHI2 * p.gyro_noise_density * p.gyro_noise_density / dt if dt > 0.0 else 0.0
    acc_allow = REST_NOISE_CHI2 * p.acc_noise_g * p.acc_noise_g
    if (
        dg >= p.rest_gyro_rps**2 + gyro_allow
        or da >= p.rest_acc_g**2 + acc_allow
        or glp_max > p.bias_clip_rps
        or not y_ok
        or gyro_bad
    ):
        s.rest_s = 0.0
    else:
        s.rest_s += dt
    return s.rest_s >= p.rest_min_s and dt > 0.0


@jit(inline=True)
def _drift_update(s, P, w, dt, p, k):
    """At rest the gyro reads its own drift: y_w = dw + noise (C = [0 I]), noise variance density^2 / dt.

    r moves by E dtheta and is left so (not unit, P on the old plane) for the tilt update that
    follows, as the 6-state filter left it for its projection; `rebase_tangent` settles it.
    """
    x = s.x
    _update_drift(s, P, w[0] - x[3], w[1] - x[4], w[2] - x[5], p.gyro_noise_density * p.gyro_noise_density / dt, k)
    s.tilt_moved = 1.0


@jit(inline=True)
def _gps_fix(s, gps_speed):
    """A new GPS fix (a finite speed this sample): its speed and the speed change from the last one."""
    if not (gps_speed == gps_speed):
        return
    age = s.clock_s - s.fix_t_s
    if age <= 3.0 and age > 0.0 and s.fix_speed_mps == s.fix_speed_mps:
        s.fix_dspeed_mps2 = (gps_speed - s.fix_speed_mps) / age
    else:
        s.fix_dspeed_mps2 = 0.0
    s.fix_interval_s = age if age > 0.0 else math.inf
    s.fix_t_s = s.clock_s
    s.fix_speed_prev_mps = s.fix_speed_mps
    s.fix_speed_mps = gps_speed


@jit(inline=True)
def _standing_still(s, P, y, rest, dt, p):
    """Is the vehicle standing, so that the specific force is gravity alone? (docs/fusion.md, "Standing still")

    Quiet sensors are not enough (a car braking hard at a constant 0.9 g is quiet too): the GPS
    must say the vehicle stands, in its last two fixes (a car that has stopped, not one whose last
    fix caught its last metres). Without recent fixes nothing can say it. A fix speaks until the
    next one is due: 1.5 of its interval, at most 1.5 s (the batch's fixes come every sample while
    its speed profile says standing, so when they end the car has begun to move; lingering a
    second and a half there took the pull-away's first metres for gravity).
    """
    y_ok = y[0] == y[0] and y[1] == y[1] and y[2] == y[2]
    age = s.clock_s - s.fix_t_s
    standing = (
        rest
        and age <= min(1.5, 1.5 * s.fix_interval_s)
        and s.fix_speed_mps < STILL_SPEED_MPS
        and s.fix_speed_prev_mps < STILL_SPEED_MPS
    )
    if not standing:
        s.still = 0.0
        return False
    if not (y_ok and dt > 0.0):
        return s.still > 0.0
    r = s.x[0:3]
    ref = s.still_ref
    if s.still == 0.0:
        # enter: the force agrees with the tilt as far as the tilt is known (a car braking smoothly
        # through its last metres is quiet, and its last fix can say 0.2 m/s, while the force is
        # 10 deg off gravity)
        e2 = (y[0] - r[0]) ** 2 + (y[1] - r[1]) ** 2 + (y[2] - r[2]) ** 2
        if e2 <= STILL_JUMP_CHI2 * (p.acc_noise_density_g * p.acc_noise_density_g / dt + 0.5 * (P[0, 0] + P[1, 1])):
            s.still = 1.0
            for i in range(3):
                ref[i] = y[i]
        return s.still > 0.0
    # leave as soon as the force moves off the gravity seen while standing, beyond its white noise:
    # a car pulling away is quiet for the rest detector and standing for the last fix for up to a
    # second, and its acceleration grows too smoothly to show from one sample to the next. The
    # anchor is a slow average (STILL_REF_S), so it does not follow that growth. The departure is
    # motion: the rest timer starts again.
    e2 = (y[0] - ref[0]) ** 2 + (y[1] - ref[1]) ** 2 + (y[2] - ref[2]) ** 2
    if e2 > STILL_JUMP_CHI2 * p.acc_noise_density_g * p.acc_noise_density_g / dt:
        s.still = 0.0
        s.rest_s = 0.0
        return False
    a_ref = min(dt / STILL_REF_S, 1.0)
    for i in range(3):
        ref[i] += a_ref * (y[i] - ref[i])
    return True


@jit(inline=True)
def _gps_compensated(s, y, w, still):
    """The specific force less the vehicle's own acceleration (fusion.acceleration), extrapolated
    causally from the last two GPS fixes: [dV/dt, V wz, -V wy] in the paper's body frame.

    The rates are the measured ones, as in the batch path: with the estimated drift inside, the
    compensation closed a loop the filter's Jacobian does not know (roll error traded against the
    z drift, up to 1.2 deg/s at 100 Hz). Standing still nothing is removed: the fixes' 0.05 m/s
    speed noise differenced at 1 Hz is a fake 0.07 m/s^2.
    Returns the compensated force (g) and whether a fix was recent enough to use.
    """
    y0, y1, y2 = y[0], y[1], y[2]
    age = s.clock_s - s.fix_t_s
    if still or not (age <= 1.5 and s.fix_speed_mps == s.fix_speed_mps):
        return y0, y1, y2, False
    v = max(0.0, s.fix_speed_mps + s.fix_dspeed_mps2 * age)
    y0 -= s.fix_dspeed_mps2 / G0
    y1 -= v * w[2] / G0
    y2 -= -v * w[1] / G0
    return y0, y1, y2, True


@jit(inline=True)
def _velocity_difference(s, P, y, gps_speed, speed_is_ground, dt, gyro_bad, still, p, k):
    """Gravity from the GPS velocity difference (docs/fusion.md, "The accelerometer is not gravity").

    In the quasi-inertial frame gravity is constant, so the specific force integrated from one fix
    to the next is g T + v(t_k) - v(t_k-1): every part of the vehicle's motion (braking, the turn's
    centripetal term, a climb) is in the velocity difference, with no lag, because force and
    velocity cover the same interval. The velocity is V along body X (the speed along X: climb
    included), turned into the frame by the gyro attitude at the fix. At the fix, gravity in
    today's body axes is a tilt measurement whose noise is the fixes' speed noise over T.
    An airspeed (speed_is_ground 0: flying) is no inertial velocity: a gust changes it by a
    metre per second without any acceleration, and in wind the ground velocity is not along X;
    such a fix ends the interval and the per-sample update carries on.
    Returns True if this sample was such a fix and its measurement was used.
    """
    if not (p.gps_speed_noise_mps > 0.0):
        return False
    q = s.q_inertial
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    acc = s.vel_force_gs
    if gyro_bad or not (y[0] == y[0] and y[1] == y[1] and y[2] == y[2]) or s.vel_span_s > VEL_MAX_SPAN_S:
        s.vel_span_s = -1.0  # the interval is broken: wait for the next fix
    elif s.vel_span_s >= 0.0:
        f0, f1, f2 = _qrot(q0, q1, q2, q3, y[0], y[1], y[2])
        acc[0] += f0 * dt
        acc[1] += f1 * dt
        acc[2] += f2 * dt
        s.vel_span_s += dt
    if not (gps_speed == gps_speed):
        return False
    if not (speed_is_ground > 0.0):
        s.vel_span_s = -1.0
        return False
    v0, v1, v2 = _qrot(q0, q1, q2, q3, gps_speed / G0, 0.0, 0.0)
    span = s.vel_span_s
    used = False
    if span >= VEL_MIN_SPAN_S and not still:
        pv = s.vel_prev_gs
        g0 = (acc[0] - (v0 - pv[0])) / span
        g1 = (acc[1] - (v1 - pv[1])) / span
        g2 = (acc[2] - (v2 - pv[2])) / span
        m0, m1, m2 = _qrot(q0, -q1, -q2, -q3, g0, g1, g2)
        ny = math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
        if abs(ny - 1.0) <= p.acc_gate_g:
            sv = p.gps_speed_noise_mps / (G0 * span)
            rvar = p.acc_noise_g * p.acc_noise_g + 2.0 * sv * sv
            r = s.x[0:3]
            _update_tilt(s, P, m0 - r[0], m1 - r[1], m2 - r[2], rvar, k)
            s.vel_update_t_s = s.clock_s
            used = True
    acc[0] = 0.0
    acc[1] = 0.0
    acc[2] = 0.0
    s.vel_span_s = 0.0
    s.vel_prev_gs[0], s.vel_prev_gs[1], s.vel_prev_gs[2] = v0, v1, v2
    return used


@jit(inline=True)
def _inertial_average(s, y0, y1, y2, restart):
    """The specific force averaged where gravity is constant (fusion.acceleration): rotated into the
    quasi-inertial frame, low-passed there by a critically damped second order (two first-order
    stages: an oscillating motion's acceleration is a high-pass signal, attenuated 40 dB/decade),
    and rotated back into today's body axes. An unknown rotation (gyro_bad) restarts the average,
    and so does standing still (the force is gravity: the average starts from it)."""
    q = s.q_inertial
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    a0, a1, a2 = _qrot(q0, q1, q2, q3, y0, y1, y2)
    alp = s.lp.acc
    l1 = s.acc_lp1
    l2 = s.acc_lp2
    for i in range(3):
        a_i = a0 if i == 0 else (a1 if i == 1 else a2)
        if restart:
            l1[i] = a_i
            l2[i] = a_i
        l1[i] += alp * (a_i - l1[i])
        l2[i] += alp * (l1[i] - l2[i])
    return _qrot(q0, -q1, -q2, -q3, l2[0], l2[1], l2[2])


@jit(inline=True)
def _accelerometer_update(s, P, y0, y1, y2, w, dt, still, skip, p, k):
    """Eqs. (8) and (13): y = C x + noise with C = [I 0]. R is white noise plus the motion the
    averaged force still carries (coloured, fusion.acceleration); a force more than acc_gate_g off
    1 g is no tilt measurement. r is renormalised and the basis of its tangent plane turned with it
    after the update (`_update_tilt`). True if used.

    Standing still the force is gravity and nothing else: the sample itself with the accelerometer's
    white noise (a calibration residual is the same in every sample: it moves the accelerometer's
    tilt, which the filter is to meet); no motion term, no memory of the braking.
    skip: the GPS velocity difference measures the tilt instead (the motion envelope still follows).
    w: the step's rate (rad/s), for the part of the residual motion that grows with it (`lever_residual_g`)."""
    x = s.x
    r = x[0:3]
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    nu0 = y0 - r[0]
    nu1 = y1 - r[1]
    nu2 = y2 - r[2]
    if still:
        s.motion_m2 = 0.0
        rvar = p.acc_noise_density_g * p.acc_noise_density_g / dt
    else:
        ptilt = 0.5 * (P[0, 0] + P[1, 1])  # trace P_rr / 2
        m2 = motion_envelope(
            s.motion_m2,
            y0,
            y1,
            y2,
            nu0,
            nu1,
            nu2,
            ptilt,
            p.acc_noise_g * p.acc_noise_g,
            s.lp.decay,
            p.innovation_weight,
        )
        s.motion_m2 = m2
        corr = p.acc_corr_s if p.acc_corr_s > 0.0 else p.acc_lowpass_s
        lever_g = lever_residual_g(p.motion_lever_m, w, corr)
        rvar = acc_noise_variance(
            p.acc_noise_g, m2 + p.motion_acc_g * p.motion_acc_g + lever_g * lever_g, corr, dt if dt > 0.0 else 1.0
        )
    s.acc_var = rvar
    if skip or not (abs(ny - 1.0) <= p.acc_gate_g):
        return False
    _update_tilt(s, P, nu0, nu1, nu2, rvar, k)
    return True


@jit(inline=True)
def _north_orthogonal(n, r):
    """n kept orthogonal to the corrected r (the correction is small: projecting equals turning, to 2nd order)."""
    if not orthonormalise(n, r):
        n[0], n[1], n[2] = 1.0, 0.0, 0.0
        if not orthonormalise(n, r):
            n[0], n[1], n[2] = 0.0, 1.0, 0.0
            orthonormalise(n, r)


@jit(inline=True)
def _heading_update(s, P, mag, mref, dt, p, wk):
    """Heading from the magnetometer: the sample checked against the field's reference, then the
    update of n (eq. (4)'s first column). Returns the step's flags (F_MAG_DISTURBED, F_MAG_USED)."""
    _declination_change(s, mref[2], wk)
    if not (p.use_mag > 0.0 and mag[0] == mag[0] and mag[1] == mag[1] and mag[2] == mag[2]):
        return 0
    mn, dip, sin_dip = field_norm_dip(mag, s.x[0:3])
    if not (mn > 0.0):
        return 0
    if _field_disturbed(s, mn, dip, mref, dt, p):
        return F_MAG_DISTURBED
    if _north_update(s, P, mag, sin_dip, mref, p, wk):
        return F_MAG_USED
    return 0


@jit(inline=True)
def _field_disturbed(s, mn, dip, mref, dt, p):
    """Is the field sample off its reference (norm by mag_norm_tol, dip by mag_dip_tol_rad)?

    The reference is the WMM's (mref) when given, else learnt from undisturbed samples, and a
    different field that stays mag_new_field_s becomes the new one (as VQF does).
    """
    if mref[0] == mref[0] and mref[1] == mref[1]:
        return abs(mn - mref[0]) > p.mag_norm_tol * mref[0] or abs(dip - mref[1]) > p.mag_dip_tol_rad
    if s.mag_ref_set == 0.0:
        s.mag_ref_norm_ut = mn
        s.mag_ref_dip_rad = dip
        s.mag_cand_norm_ut = mn
        s.mag_cand_dip_rad = dip
        s.mag_ref_set = 1.0
    disturbed = (
        abs(mn - s.mag_ref_norm_ut) > p.mag_norm_tol * s.mag_ref_norm_ut
        or abs(dip - s.mag_ref_dip_rad) > p.mag_dip_tol_rad
    )
    ac = s.lp.mag_cand
    s.mag_cand_norm_ut += ac * (mn - s.mag_cand_norm_ut)
    s.mag_cand_dip_rad += ac * (dip - s.mag_cand_dip_rad)
    if disturbed:
        s.mag_disturbed_s += dt
        if s.mag_disturbed_s >= p.mag_new_field_s:
            s.mag_ref_norm_ut = s.mag_cand_norm_ut
            s.mag_ref_dip_rad = s.mag_cand_dip_rad
            s.mag_disturbed_s = 0.0
    else:
        ar = s.lp.mag_ref
        s.mag_disturbed_s = 0.0
        s.mag_ref_norm_ut += ar * (mn - s.mag_ref_norm_ut)
        s.mag_ref_dip_rad += ar * (dip - s.mag_ref_dip_rad)
    return disturbed


@jit(inline=True)
def _declination_change(s, decl_rad, wk):
    """Take the declination (magnetic to true north, rad) for this step; n follows a change of it.

    A new declination (the live path learns it at the first fix, after heading has run on
    magnetic north) is a new reference for north, not a measurement: n turns by the change about
    r at once, as measured_north turns the field, so heading is true from that sample on. Weighed
    in as a measurement it took minutes (the heading filter's gain is small once it has settled)
    and left the live heading the declination away from the batch's, which has it from the start.
    """
    if decl_rad == s.decl_rad and s.decl_cos != 0.0:
        return
    if s.heading_set != 0.0 and s.decl_cos != 0.0:
        n_prev = wk.n_prev
        n_prev[0], n_prev[1], n_prev[2] = s.n[0], s.n[1], s.n[2]
        rotate_about(n_prev, s.x[0:3], decl_rad - s.decl_rad, s.n)
        orthonormalise(s.n, s.x[0:3])
    s.decl_rad = decl_rad
    s.decl_cos = math.cos(decl_rad)
    s.decl_sin = math.sin(decl_rad)


@jit(inline=True)
def _north_update(s, P, mag, sin_dip, mref, p, wk):
    """The scalar heading update of n toward the measured true north (fusion.heading); True if used.

    The field's noise grows by tan(dip) times the tilt variance: tilt error leaks into the
    horizontal field. The first usable sample sets n outright.
    """
    n = s.n
    r = s.x[0:3]
    nm = wk.north_meas
    if not measured_north(mag, r, s.decl_cos, s.decl_sin, nm):
        return False
    if s.heading_set == 0.0:
        n[0], n[1], n[2] = nm[0], nm[1], nm[2]
        s.heading_var = p.mag_heading_noise_rad * p.mag_heading_noise_rad
        s.heading_set = 1.0
        s.heading_mount_cov = 0.0  # n set outright: a mount yaw assumed without a field is learnt afresh
        s.mount_yaw_set = 0.0
    else:
        td2 = min(sin_dip * sin_dip / max(1.0 - sin_dip * sin_dip, 1e-12), TAN2_DIP_MAX)
        rh = p.mag_heading_noise_rad * p.mag_heading_noise_rad + td2 * 0.5 * (P[0, 0] + P[1, 1])
        delta = heading_innovation(n, nm, r)
        sh = s.heading_var + rh
        kh = s.heading_var / sh
        n_prev = wk.n_prev
        n_prev[0], n_prev[1], n_prev[2] = n[0], n[1], n[2]
        rotate_about(n_prev, r, kh * delta, n)
        s.heading_var *= 1.0 - kh
        # the mount yaw, correlated with the heading through earlier courses, follows (H = [1, 0])
        cov = s.heading_mount_cov
        if cov != 0.0:  # 0 until a course has come
            s.mount_yaw_rad = wrap_pi(s.mount_yaw_rad + cov / sh * delta)
            s.mount_yaw_var -= cov * cov / sh
            s.heading_mount_cov = cov * (1.0 - kh)
    orthonormalise(n, r)
    return True


@jit
def _course_update(s, c, v, speed_is_ground, dt, p, wk):
    """The GPS course over ground as a heading measurement, through the mount yaw m (docs/fusion.md).

    c, v: the course over ground (clockwise from true north, rad) and the ground speed (m/s) of a
    fix at this sample, NaN otherwise (two numbers, not a row: a row's view passed to the
    compiled step costs its reference counting every sample, 5-6 % of the kernel). The course is the direction of travel, not the board's heading:
    board heading h = course + m. Heading and mount yaw are filtered jointly (their variances and
    covariance): the measurement is course = h - m, H = [1, -1]. Where the field is trusted, both
    see the course and the field, and m is learnt; where it is disturbed or absent the course
    carries h through the learnt m. Without any field sample m cannot be learnt: board X is taken
    along travel (m = 0, within mount_yaw_along_x_std_rad), the assumption the GPS compensation
    already makes. Used only over the ground (an aircraft crabs by the wind correction angle) and
    at course_min_speed_mps or faster; its noise is the fix's velocity noise over the speed, the
    vehicle's side slip and the turn over the fix's latency. With a field, a course far off the
    heading less m is refused (an outlier), and a run of them means the board was re-mounted: m is
    learnt afresh. Returns F_COURSE_USED if used.
    """
    if not (p.use_course > 0.0 and c == c and speed_is_ground > 0.0 and v >= p.course_min_speed_mps):
        return 0
    r = s.x[0:3]
    u = wk.u
    yaw_rate = u[0] * r[0] + u[1] * r[1] + u[2] * r[2]
    lag = yaw_rate * (p.course_latency_s + dt)
    sn = p.course_vel_noise_mps / v
    rc = sn * sn + p.course_slip_rad * p.course_slip_rad + lag * lag
    if s.mount_yaw_set == 0.0:
        # the first course: with a field, m is unknown (learnt from here); without, board X along travel
        s.mount_yaw_rad = 0.0
        s.mount_yaw_var = math.pi * math.pi if s.heading_set != 0.0 else p.mount_yaw_along_x_std_rad**2
        s.heading_mount_cov = 0.0
        s.mount_yaw_set = 1.0
    h = -paper_heading(r, s.n)
    delta = wrap_pi(c - (h - s.mount_yaw_rad))
    sc = s.heading_var - 2.0 * s.heading_mount_cov + s.mount_yaw_var + rc
    if s.heading_set != 0.0 and delta * delta > COURSE_GATE_CHI2 * sc:
        s.course_rejected_n += 1.0
        if s.course_rejected_n < COURSE_REMOUNT_N:
            return 0
        s.mount_yaw_var = math.pi * math.pi  # re-mounted: m unknown, learnt from this course on
        s.heading_mount_cov = 0.0
        sc = s.heading_var + s.mount_yaw_var + rc
    s.course_rejected_n = 0.0
    phh, phm, pmm = s.heading_var, s.heading_mount_cov, s.mount_yaw_var
    gh = phh - phm  # P H^T
    gm = phm - pmm
    n_prev = wk.n_prev
    n_prev[0], n_prev[1], n_prev[2] = s.n[0], s.n[1], s.n[2]
    rotate_about(n_prev, r, gh / sc * delta, s.n)  # turns the clockwise heading by the angle
    orthonormalise(s.n, r)
    s.mount_yaw_rad = wrap_pi(s.mount_yaw_rad + gm / sc * delta)
    s.heading_var = phh - gh * gh / sc
    s.heading_mount_cov = phm - gh * gm / sc
    s.mount_yaw_var = pmm - gm * gm / sc
    return F_COURSE_USED


@jit(inline=True)
def wrap_pi(a):
    """The angle a (rad) in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@jit
def _init(s, P, w, y, p):
    ny = math.sqrt(y[0] * y[0] + y[1] * y[1] + y[2] * y[2])
    if not (ny > 0.0):
        return False
    x = s.x
    for i in range(3):
        x[i] = y[i] / ny
        x[3 + i] = 0.0
        s.rest_gyro[i] = w[i]
        s.rest_acc[i] = y[i]
        s.gyro_prev[i] = w[i] if w[i] == w[i] else 0.0
        if not (w[i] == w[i]):
            s.rest_gyro[i] = 0.0
    r = x[0:3]
    t2 = p.tilt_init_std_rad * p.tilt_init_std_rad
    b2 = p.bias_init_std_rps * p.bias_init_std_rps
    for i in range(5):
        for j in range(5):
            P[i, j] = 0.0
    P[0, 0] = t2  # t2 I2 on the tangent plane: t2 (I - r r^T) in the 6-state form
    P[1, 1] = t2
    for i in range(3):
        P[2 + i, 2 + i] = b2
    # north: from the field if there is one, else the horizontal projection of body X (heading 0)
    n = s.n
    n[0], n[1], n[2] = 1.0, 0.0, 0.0
    if not orthonormalise(n, r):
        n[0], n[1], n[2] = 0.0, 0.0, 1.0
        orthonormalise(n, r)
    # the tangent plane's basis: e1 = n (unit, perpendicular to r), e2 = r x e1
    e = s.e
    for i in range(3):
        e[0, i] = n[i]
    _cross_into(r, e[0], e[1])
    s.tilt_moved = 0.0
    s.heading_var = p.heading_init_std_rad * p.heading_init_std_rad
    s.heading_set = 0.0
    s.mount_yaw_rad = 0.0
    s.mount_yaw_var = 0.0
    s.heading_mount_cov = 0.0
    s.mount_yaw_set = 0.0
    s.course_rejected_n = 0.0
    s.mag_ref_set = 0.0
    s.rest_s = 0.0
    s.motion_m2 = 0.0
    s.mag_disturbed_s = 0.0
    s.clock_s = 0.0
    s.fix_t_s = -1e300
    s.fix_speed_mps = math.nan
    s.fix_speed_prev_mps = math.nan
    s.fix_dspeed_mps2 = 0.0
    s.fix_interval_s = math.inf
    s.still = 0.0
    s.vel_span_s = -1.0
    s.vel_update_t_s = -1e300
    q = s.q_inertial
    q[0] = 1.0
    q[1] = 0.0
    q[2] = 0.0
    q[3] = 0.0
    for i in range(3):
        s.acc_lp1[i] = y[i]
        s.acc_lp2[i] = y[i]
    s.lp.dt = -1.0
    s.lp_alt.dt = -1.0
    s.initialised = 1.0
    return True


@jit(inline=True)
def predict_tangent(r, e, n, P, u, dt, p, wk):
    """Time update over dt at bias-corrected rate u (eqs. 9-12), P over [dtheta, dw]: r, n and the
    tangent plane's basis rotated exactly, P = Phi P Phi^T + Q.

    The basis turns with r (e_i' = Exp(-u dt) e_i), so the tilt block of Phi is I2 and the drift's is
    A = E'^T Phi_rb = -dt E^T [r x] Jr(-u dt) (Phi_rb = -dt Exp(-u dt) [r x] Jr, ekf_model), whose rows
    are dt e2^T Jr and -dt e1^T Jr (e1 x e2 = r): from the old basis, not the rotated one, so P's
    update need not wait for the rotation. P_tt' = P_tt + A P_bt + P_tb A^T + A P_bb A^T,
    P_tb' = P_tb + A P_bb, P_bb' = P_bb: what `predict` does with the 6x6, in a third of the
    products. Q as there, in the basis: qa I2, Q_tb = qx E'^T [r' x].
    Returns the half-angle terms of the step's rotation and the heading variance it adds.
    """
    rot = wk.rot
    jr = wk.jr
    ch, sh_t = rotation_and_jacobian(-u[0] * dt, -u[1] * dt, -u[2] * dt, rot, jr)
    _tangent_transition(e, P, jr, dt, wk)  # P <- Phi P Phi^T
    r0 = rot[0, 0] * r[0] + rot[0, 1] * r[1] + rot[0, 2] * r[2]
    r1 = rot[1, 0] * r[0] + rot[1, 1] * r[1] + rot[1, 2] * r[2]
    r2 = rot[2, 0] * r[0] + rot[2, 1] * r[1] + rot[2, 2] * r[2]
    n0 = rot[0, 0] * n[0] + rot[0, 1] * n[1] + rot[0, 2] * n[2]
    n1 = rot[1, 0] * n[0] + rot[1, 1] * n[1] + rot[1, 2] * n[2]
    n2 = rot[2, 0] * n[0] + rot[2, 1] * n[1] + rot[2, 2] * n[2]
    f = unit_factor(r0 * r0 + r1 * r1 + r2 * r2)
    r[0], r[1], r[2] = r0 * f, r1 * f, r2 * f
    n[0], n[1], n[2] = n0, n1, n2
    # e1 rotated, kept perpendicular to r and unit against rounding; e2 = r x e1
    a0 = rot[0, 0] * e[0, 0] + rot[0, 1] * e[0, 1] + rot[0, 2] * e[0, 2]
    a1 = rot[1, 0] * e[0, 0] + rot[1, 1] * e[0, 1] + rot[1, 2] * e[0, 2]
    a2 = rot[2, 0] * e[0, 0] + rot[2, 1] * e[0, 1] + rot[2, 2] * e[0, 2]
    d = a0 * r[0] + a1 * r[1] + a2 * r[2]
    a0 -= d * r[0]
    a1 -= d * r[1]
    a2 -= d * r[2]
    g = unit_factor(a0 * a0 + a1 * a1 + a2 * a2)
    e[0, 0], e[0, 1], e[0, 2] = a0 * g, a1 * g, a2 * g
    _cross_into(r, e[0], e[1])
    # Q: angle noise from gyro white noise, scale error and integrated drift walk (Van Loan, first terms)
    un2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
    qg = p.gyro_noise_density * p.gyro_noise_density * dt
    qs = p.gyro_scale_error * p.gyro_scale_error * un2 * p.gyro_scale_corr_s * dt  # (scale error x |u|)^2, no sqrt
    qb = p.gyro_bias_walk * p.gyro_bias_walk
    qa = qg + qs + qb * dt * dt * dt / 3.0
    qx = -qb * dt * dt / 2.0
    P[0, 0] += qa
    P[1, 1] += qa
    # Q_tb = qx E'^T [r' x]: its rows are qx (e1 x r)^T = -qx e2^T and qx (e2 x r)^T = qx e1^T
    for m in range(3):
        v0 = P[0, 2 + m] - qx * e[1, m]
        v1 = P[1, 2 + m] + qx * e[0, m]
        P[0, 2 + m] = v0
        P[2 + m, 0] = v0
        P[1, 2 + m] = v1
        P[2 + m, 1] = v1
    for i in range(2, 5):
        P[i, i] += qb * dt
    # heading variance: same angle noise plus drift uncertainty about up
    pbu = 0.0
    for i in range(3):
        for j in range(3):
            pbu += r[i] * P[2 + i, 2 + j] * r[j]
    return ch, sh_t, qa + pbu * dt * dt


@jit(inline=True)
def _tangent_transition(e, P, jr, dt, wk):
    """P <- Phi P Phi^T over [dtheta, dw] with Phi = [[I2, A], [0, I3]], A = dt [e2^T Jr; -e1^T Jr]
    (`predict_tangent`), A and G = A P_bb in the scratch."""
    at = wk.a_tb
    gt = wk.g_tb
    for j in range(3):
        at[0, j] = dt * (e[1, 0] * jr[0, j] + e[1, 1] * jr[1, j] + e[1, 2] * jr[2, j])
        at[1, j] = -dt * (e[0, 0] * jr[0, j] + e[0, 1] * jr[1, j] + e[0, 2] * jr[2, j])
    for i in range(2):
        for j in range(3):
            gt[i, j] = at[i, 0] * P[2, 2 + j] + at[i, 1] * P[3, 2 + j] + at[i, 2] * P[4, 2 + j]
    for i in range(2):
        for j in range(i, 2):
            v = P[i, j]
            for m in range(3):
                v += at[i, m] * P[j, 2 + m] + P[i, 2 + m] * at[j, m] + gt[i, m] * at[j, m]
            P[i, j] = v
            P[j, i] = v
    for i in range(2):
        for m in range(3):
            v = P[i, 2 + m] + gt[i, m]
            P[i, 2 + m] = v
            P[2 + m, i] = v


@jit(inline=True)
def _update_tilt(s, P, nu0, nu1, nu2, rvar, k):
    """Measurement update of r by a 3-vector y = r + noise (C = [I 0], eqs. 8, 13), noise rvar I3.

    With P tangent, the 3-D update is exactly a 2-D one on nu2 = E^T nu with S2 = P_tt + rvar I2
    (Woodbury: S^-1 = E S2^-1 E^T + r r^T / rvar, and P's r rows are E P_t.). r <- r + E dtheta,
    then unit, with the basis turned onto the new plane (`rebase_tangent`).
    """
    x = s.x
    e = s.e
    n0 = e[0, 0] * nu0 + e[0, 1] * nu1 + e[0, 2] * nu2
    n1 = e[1, 0] * nu0 + e[1, 1] * nu1 + e[1, 2] * nu2
    s00 = P[0, 0] + rvar
    s11 = P[1, 1] + rvar
    s01 = P[0, 1]
    det = s00 * s11 - s01 * s01
    if not (det > 0.0):
        return
    inv = 1.0 / det
    for i in range(5):
        p0 = P[i, 0]
        p1 = P[i, 1]
        k[i, 0] = (p0 * s11 - p1 * s01) * inv
        k[i, 1] = (p1 * s00 - p0 * s01) * inv
    dth0 = k[0, 0] * n0 + k[0, 1] * n1
    dth1 = k[1, 0] * n0 + k[1, 1] * n1
    for i in range(3):
        x[i] += e[0, i] * dth0 + e[1, i] * dth1
        x[3 + i] += k[2 + i, 0] * n0 + k[2 + i, 1] * n1
    # P <- P - K C P (C P = rows 0-1 of P, kept in k[:, 3:5]), symmetric: upper triangle mirrored
    for j in range(5):
        k[j, 3] = P[0, j]
        k[j, 4] = P[1, j]
    for i in range(5):
        k0 = k[i, 0]
        k1 = k[i, 1]
        for j in range(i, 5):
            v = P[i, j] - (k0 * k[j, 3] + k1 * k[j, 4])
            P[i, j] = v
            P[j, i] = v
    rebase_tangent(s, P)


@jit(inline=True)
def _update_drift(s, P, nu0, nu1, nu2, rvar, k):
    """Measurement update of the drift by a 3-vector y = dw + noise (C = [0 I]), noise rvar I3.

    r moves by E dtheta (the drift's correlation with the tilt) and is not made unit here.
    """
    x = s.x
    e = s.e
    s00 = P[2, 2] + rvar
    s11 = P[3, 3] + rvar
    s22 = P[4, 4] + rvar
    s01 = P[2, 3]
    s02 = P[2, 4]
    s12 = P[3, 4]
    c00 = s11 * s22 - s12 * s12
    c01 = s02 * s12 - s01 * s22
    c02 = s01 * s12 - s02 * s11
    c11 = s00 * s22 - s02 * s02
    c12 = s01 * s02 - s00 * s12
    c22 = s00 * s11 - s01 * s01
    det = s00 * c00 + s01 * c01 + s02 * c02
    if not (det > 0.0):
        return
    inv = 1.0 / det
    for i in range(5):
        p0 = P[i, 2]
        p1 = P[i, 3]
        p2 = P[i, 4]
        k[i, 0] = (p0 * c00 + p1 * c01 + p2 * c02) * inv
        k[i, 1] = (p0 * c01 + p1 * c11 + p2 * c12) * inv
        k[i, 2] = (p0 * c02 + p1 * c12 + p2 * c22) * inv
    dth0 = k[0, 0] * nu0 + k[0, 1] * nu1 + k[0, 2] * nu2
    dth1 = k[1, 0] * nu0 + k[1, 1] * nu1 + k[1, 2] * nu2
    for i in range(3):
        x[i] += e[0, i] * dth0 + e[1, i] * dth1
        x[3 + i] += k[2 + i, 0] * nu0 + k[2 + i, 1] * nu1 + k[2 + i, 2] * nu2
    # P <- P - K C P (C P = rows 2-4 of P, kept in k[:, 3:]), symmetric: upper triangle mirrored
    for j in range(5):
        k[j, 3] = P[2, j]
        k[j, 4] = P[3, j]
        k[j, 5] = P[4, j]
    for i in range(5):
        k0 = k[i, 0]
        k1 = k[i, 1]
        k2 = k[i, 2]
        for j in range(i, 5):
            v = P[i, j] - (k0 * k[j, 3] + k1 * k[j, 4] + k2 * k[j, 5])
            P[i, j] = v
            P[j, i] = v


@jit(inline=True)
def rebase_tangent(s, P):
    """r made unit after an update moved it, the basis turned onto its new tangent plane, and P
    expressed there.

    The basis turns by the smallest rotation taking the old plane's normal m = e1 x e2 to the new r:
    e_i' = e_i - beta_i (m + r) / (1 + m.r), beta = E^T r, m.r = sqrt(1 - |beta|^2) (a rotation, so
    the basis stays orthonormal; for a small correction no square root or division). Old coordinates to new: M = E'^T E = I - beta beta^T / (1 + m.r), so
    P_tt <- M P_tt M^T, P_tb <- M P_tb, and the 6x6 embedding is what `project_to_sphere` gives:
    (I - r r^T) E P E^T (I - r r^T) = E' M P M^T E'^T.
    """
    r = s.x[0:3]
    e = s.e
    m0 = e[0, 1] * e[1, 2] - e[0, 2] * e[1, 1]
    m1 = e[0, 2] * e[1, 0] - e[0, 0] * e[1, 2]
    m2 = e[0, 0] * e[1, 1] - e[0, 1] * e[1, 0]
    f = unit_factor_near(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    r[0] *= f
    r[1] *= f
    r[2] *= f
    b0 = e[0, 0] * r[0] + e[0, 1] * r[1] + e[0, 2] * r[2]
    b1 = e[1, 0] * r[0] + e[1, 1] * r[1] + e[1, 2] * r[2]
    g = half_turn_factor(b0 * b0 + b1 * b1, m0 * r[0] + m1 * r[1] + m2 * r[2])  # 1 / (1 + m.r)
    w0 = m0 + r[0]
    w1 = m1 + r[1]
    w2 = m2 + r[2]
    gb0 = g * b0
    gb1 = g * b1
    m00 = 1.0 - gb0 * b0
    m01 = -gb0 * b1
    m11 = 1.0 - gb1 * b1
    p00 = P[0, 0]
    p01 = P[0, 1]
    p11 = P[1, 1]
    t00 = m00 * p00 + m01 * p01
    t01 = m00 * p01 + m01 * p11
    t10 = m01 * p00 + m11 * p01
    t11 = m01 * p01 + m11 * p11
    P[0, 0] = t00 * m00 + t01 * m01
    v = t00 * m01 + t01 * m11
    P[0, 1] = v
    P[1, 0] = v
    P[1, 1] = t10 * m01 + t11 * m11
    for j in range(2, 5):
        q0 = P[0, j]
        q1 = P[1, j]
        v0 = m00 * q0 + m01 * q1
        v1 = m01 * q0 + m11 * q1
        P[0, j] = v0
        P[j, 0] = v0
        P[1, j] = v1
        P[j, 1] = v1
    e[0, 0] -= gb0 * w0
    e[0, 1] -= gb0 * w1
    e[0, 2] -= gb0 * w2
    e[1, 0] -= gb1 * w0
    e[1, 1] -= gb1 * w1
    e[1, 2] -= gb1 * w2
    s.tilt_moved = 0.0


@jit(inline=True)
def _cross_into(a, b, out):
    """out = a x b."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@jit(inline=True)
def tilt_rr(e, P, i, j):
    """Element (i, j) of the 3x3 tilt covariance P_rr = E P_tt E^T (the 6-state filter's r block)."""
    return e[0, i] * (P[0, 0] * e[0, j] + P[0, 1] * e[1, j]) + e[1, i] * (P[0, 1] * e[0, j] + P[1, 1] * e[1, j])


@jit(inline=True)
def embed_upper(e, P, out):
    """out (21,): the upper triangle, row by row, of the 6x6 covariance of eq. (7)'s x that P over
    [dtheta, dw] stands for: P_rr = E P_tt E^T, P_rb = E P_tb, P_bb (`unpack_upper` reads it)."""
    m = 0
    for i in range(6):
        for j in range(i, 6):
            if j < 3:
                v = tilt_rr(e, P, i, j)
            elif i < 3:
                v = e[0, i] * P[0, j - 1] + e[1, i] * P[1, j - 1]
            else:
                v = P[i - 1, j - 1]
            out[m] = v
            m += 1


@jit(inline=True)
def _qg_integrate(q, u, dt, c, sh_t):
    """q <- q (x) Exp(u dt): gyro-only attitude of the quasi-inertial frame used by the low-pass.

    c, sh_t = cos(t/2), sin(t/2)/t of the step's rotation angle t (from the transition).
    """
    h0 = u[0] * dt
    h1 = u[1] * dt
    h2 = u[2] * dt
    b0, b1, b2, b3 = c, sh_t * h0, sh_t * h1, sh_t * h2
    a0, a1, a2, a3 = q[0], q[1], q[2], q[3]
    q0 = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    q1 = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    q2 = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    q3 = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0
    f = unit_factor(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q[0], q[1], q[2], q[3] = q0 * f, q1 * f, q2 * f, q3 * f


@jit(inline=True)
def _qrot(q0, q1, q2, q3, v0, v1, v2):
    """Rotate v by unit quaternion q (q v q*)."""
    t0 = 2.0 * (q2 * v2 - q3 * v1)
    t1 = 2.0 * (q3 * v0 - q1 * v2)
    t2 = 2.0 * (q1 * v1 - q2 * v0)
    return (v0 + q0 * t0 + (q2 * t2 - q3 * t1), v1 + q0 * t1 + (q3 * t0 - q1 * t2), v2 + q0 * t2 + (q1 * t1 - q2 * t0))


@jit(inline=True)
def paper_heading(r, n):
    """psi of eq. (4) (grows toward west) from r (3rd column) and n (1st column)."""
    w0 = r[1] * n[2] - r[2] * n[1]
    return math.atan2(w0, n[0])


@jit(inline=True)
def _swap_lowpass(a, b):
    a.dt, b.dt = b.dt, a.dt
    a.rest, b.rest = b.rest, a.rest
    a.acc, b.acc = b.acc, a.acc
    a.decay, b.decay = b.decay, a.decay
    a.mag_ref, b.mag_ref = b.mag_ref, a.mag_ref
    a.mag_cand, b.mag_cand = b.mag_cand, a.mag_cand


@jit
def filter_step(st, P, w, y, mag, gps_speed, speed_is_ground, course, mref, dt, prm, work):
    """Advance the filter by one sample; returns the sample's flags.

    st, P, work from `new_state()`, prm from `FilterParams.record()`. w gyro (rad/s), y specific
    force in g (eq. 8), mag (uT, NaN if none), gps_speed (m/s at a fix at this sample, else NaN:
    the speed along body X), speed_is_ground (1.0 if that speed is the GPS's over the ground, 0.0 if
    an airspeed: only a ground speed gives the velocity difference), course = (GPS course over
    ground clockwise from true north, rad; ground speed m/s) at a fix at this sample, else NaN,
    mref = (field norm uT, dip rad, declination rad; NaN norm/dip = learn them), dt since the
    previous sample.
    """
    return _step(st[0], P, w, y, mag, gps_speed, speed_is_ground, course[0], course[1], mref, dt, prm[0], work[0])


@jit
def forward(
    t,
    gyro,
    y,
    mag,
    gps_speed,
    ground,
    course,
    mref,
    prm,
    xs,
    ps,
    psi_filt,
    phs,
    psi_pred,
    ph_pred,
    ph_mount,
    flags,
    st,
    P,
    work,
):
    """Batch forward pass: filter_step over every sample, storing what the smoother reads.

    Per sample: the state xs (6), in ps (21: `store_tangent`) the upper triangle of the 5x5 P row
    by row (P is exactly symmetric, every stage mirrors what it writes) and the basis of its
    tangent plane, e1 and e2 (as the filter has them: e2 = r x e1 only to rounding after an
    update's rebase), the filtered heading psi_filt and its variance phs, the heading prior after
    the time update (psi_pred, ph_pred), ph_mount and the flags: 33
    numbers, where the full P, north and the quasi-inertial frame were 53 (the smoother read
    north only for the heading, and the frame is pass 1's). The heading variances are those
    given the mount yaw (`_course_update`); ph_mount is the rest, the share of the heading's
    variance the mount yaw's error explains: one error common to all samples (the mount does not
    move), which the smoother cannot average away, so it smooths the rest and ph_mount is added
    back to its variance (fusion.estimation). Without a course ph_mount is 0.
    st, P, work: a fresh `new_state()` (compiled code allocates nothing), or what an earlier call
    left (fusion.windowed goes on over a file's next chunk: the first dt is from its t_last_s).
    """
    s = st[0]
    p = prm[0]
    wk = work[0]
    x = s.x
    nsamp = t.shape[0]
    for k in range(nsamp):
        dt = t[k] - t[k - 1] if k > 0 else t[0] - s.t_last_s  # a fresh state ignores its first dt
        common_before = _heading_mount_share(s)
        f = _step(s, P, gyro[k], y[k], mag[k], gps_speed[k], ground[k], course[k, 0], course[k, 1], mref[k], dt, p, wk)
        flags[k] = f
        for i in range(6):
            xs[k, i] = x[i]
        store_tangent(s.e, P, ps[k])
        common = _heading_mount_share(s)
        psi_filt[k] = paper_heading(x[0:3], s.n)
        phs[k] = s.heading_var - common
        psi_pred[k] = paper_heading(s.r_pred, s.n_pred)
        ph_pred[k] = s.heading_var_pred - common_before
        ph_mount[k] = common
    if nsamp > 0:
        s.t_last_s = t[nsamp - 1]


# where the basis starts in a sample's stored covariance (`store_tangent`): after P's 15
STORED_BASIS = 15


@jit(inline=True)
def store_tangent(e, P, out):
    """out (21,): the upper triangle of the 5x5 P row by row (15), then e1 and e2 (6): what the
    smoother needs of a filtered sample's covariance (fusion.smoother._unpack_stored reads it)."""
    m = 0
    for i in range(5):
        for j in range(i, 5):
            out[m] = P[i, j]
            m += 1
    for i in range(2):
        for j in range(3):
            out[STORED_BASIS + 3 * i + j] = e[i, j]


@jit(inline=True)
def _heading_mount_share(s):
    """The share of the heading's variance its covariance with the mount yaw explains (rad^2)."""
    if s.heading_mount_cov != 0.0 and s.mount_yaw_var > 0.0:
        return s.heading_mount_cov * s.heading_mount_cov / s.mount_yaw_var
    return 0.0


@jit(inline=True)
def unpack_upper(packed, out):
    """out (6, 6): the symmetric matrix whose upper triangle `embed_upper` wrote row by row in packed (21,)."""
    m = 0
    for i in range(6):
        for j in range(i, 6):
            out[i, j] = packed[m]
            out[j, i] = packed[m]
            m += 1


@jit
def forward_frame(t, gyro, y, mag, gps_speed, ground, course, mref, prm, flags, qgs, st, P, work):
    """Forward pass storing only the flags and the quasi-inertial frame: the batch's first pass,
    which needs nothing else (the states and covariances are the second pass's).

    st, P, work as for `forward`.
    """
    s = st[0]
    p = prm[0]
    wk = work[0]
    for k in range(t.shape[0]):
        dt = t[k] - t[k - 1] if k > 0 else t[0] - s.t_last_s  # a fresh state ignores its first dt
        flags[k] = _step(
            s, P, gyro[k], y[k], mag[k], gps_speed[k], ground[k], course[k, 0], course[k, 1], mref[k], dt, p, wk
        )
        for i in range(4):
            qgs[k, i] = s.q_inertial[i]
    if t.shape[0] > 0:
        s.t_last_s = t[t.shape[0] - 1]


def forward_arrays(n: int):
    """The batch's per-sample arrays: pass 1's flags and frame (`forward_frame`), pass 2's stored
    filter (`forward`, in this order after prm), and a fresh state for pass 1."""
    st, P, work = new_state()
    return dict(
        st=st,
        P=P,
        work=work,
        xs=np.zeros((n, 6)),
        ps=np.zeros((n, 21)),
        psi_filt=np.zeros(n),
        phs=np.zeros(n),
        psi_pred=np.zeros(n),
        ph_pred=np.zeros(n),
        ph_mount=np.zeros(n),
        flags=np.zeros(n, dtype=np.int64),
        qgs=np.zeros((n, 4)),
    )


# forward's stored arrays after prm, as forward_arrays names them
FORWARD_STORED = ("xs", "ps", "psi_filt", "phs", "psi_pred", "ph_pred", "ph_mount", "flags")


@jit
def forward_compact(
    t, gyro, y, mag, gps_speed, ground, course, mref, prm, rs, bs, psis, prr, phs, flags, st, P, work, t_prev
):
    """Forward pass storing only the outputs (r, drift, heading, 6 unique terms of P_rr = E P_tt E^T):
    the live numbers.

    st, P, work as for `forward`, or the state a previous call left (a file fused in chunks);
    t_prev: the time of the sample before t[0] in that case, NaN for a first call.
    """
    s = st[0]
    p = prm[0]
    wk = work[0]
    x = s.x
    for k in range(t.shape[0]):
        if k > 0:
            dt = t[k] - t[k - 1]
        elif t_prev == t_prev:  # not NaN: the state goes on from the previous chunk's last sample
            dt = t[0] - t_prev
        else:
            dt = 0.0
        flags[k] = _step(
            s, P, gyro[k], y[k], mag[k], gps_speed[k], ground[k], course[k, 0], course[k, 1], mref[k], dt, p, wk
        )
        for i in range(3):
            rs[k, i] = x[i]
            bs[k, i] = x[3 + i]
        psis[k] = paper_heading(x[0:3], s.n)
        e = s.e
        prr[k, 0] = tilt_rr(e, P, 0, 0)
        prr[k, 1] = tilt_rr(e, P, 1, 1)
        prr[k, 2] = tilt_rr(e, P, 2, 2)
        prr[k, 3] = tilt_rr(e, P, 0, 1)
        prr[k, 4] = tilt_rr(e, P, 0, 2)
        prr[k, 5] = tilt_rr(e, P, 1, 2)
        phs[k] = s.heading_var
