"""Motion states over the whole trip, and the legs they make: rest, handled, lifted, road, ship, air.

Per window of 1 s, features of what the records allow (at 5 Hz: block means of a faster
recording, so the thresholds mean the same at any rate):

- activity: spread of |a| and of the angular rate over +-2 s (rest: sensor noise only);
- vibration: RMS of the record-to-record change of |a| (a truck's wheels and engine; a ship's
  heave is slow and smooth);
- slow roll and pitch: their RMS in the 0.04-0.35 Hz band over +-30 s (scipy.signal, zero
  phase): the ship's rolling in a seaway (periods 3-25 s), absent on roads and in hands;
- speed over ground (GPS, bridged through outages), airspeed where a pitot is fitted;
- pressure altitude: height above the last rest (forks up), and above the lowest level of the
  segment so far (a climb no road makes in minutes, or cabin pressure in air freight).

Each state gets a score in 0..1 from ramps on those features (the thresholds are in
MotionConfig, with why); the sequence is the Viterbi path with a cost per switch
(transport.viterbi), so single windows do not flicker. Idle spans between segments are rest
(the board would have recorded motion). Legs are the states with short interruptions merged:
a traffic stop shorter than `stop_min_s` is part of the road leg, a taxi next to a flight is
part of the air leg.

Change-point libraries were measured for the segmentation (ruptures' KernelCPD with a linear
kernel, its C implementation, takes 0.25 s on 4,700 points and grows with the square of the
length; Pelt with an l2 cost in Python longer still): over the 0.2 s budget for a whole 4.5 h
dump, while the path over per-window scores gives boundaries and labels at once.
"""

from __future__ import annotations

import functools
from dataclasses import asdict, dataclass

import numpy as np
from scipy import signal

from transport.results import MotionPeriod
from transport.signals import ramp, running_mean, running_rms, running_std
from transport.trip import PlacedSegment, Trip
from transport.viterbi import viterbi

MODES = ("rest", "handled", "lifted", "road", "ship", "air")
VEHICLES = ("road", "ship", "air")
FEATURE_RATE_HZ = 5.0  # faster recordings are block-averaged to this before the features


@dataclass(frozen=True)
class MotionConfig:
    window_s: float = 1.0
    activity_half_s: float = 2.0
    osc_half_s: float = 30.0
    osc_band_hz: tuple = (0.04, 0.35)  # ship roll and pitch periods 3-25 s
    # rest: the board's own noise is 0.004 m/s^2 in |a| and 0.4 deg/s in rate at 5 Hz
    quiet_acc_mps2: tuple = (0.03, 0.12)
    quiet_gyro_dps: tuple = (1.0, 2.0)
    # handling: steps and hands make |a| swing by 1-2 m/s^2 and the rate by 4-15 deg/s;
    # a truck's vibration is 0.2 m/s^2 and 1-2 deg/s, a ship's rolling 2-3 deg/s
    strong_acc_mps2: tuple = (0.4, 0.8)
    strong_gyro_dps: tuple = (4.0, 7.0)
    walk_speed_mps: tuple = (3.0, 4.5)  # faster than a person walks: not carried
    vehicle_speed_mps: tuple = (1.0, 3.0)
    still_speed_mps: tuple = (0.5, 1.0)
    vibration_mps2: tuple = (0.05, 0.10)  # record-to-record |a| change: truck 0.19, ship 0.06
    smooth_mps2: tuple = (0.10, 0.16)
    osc_deg: tuple = (0.6, 1.2)  # slow roll/pitch RMS: ship 2-4 deg, truck 0.3
    # a car rolls in its turns too (figure-eights: 3-5 deg at 0.08 Hz): a seaway rolls without turning
    calm_yaw_dps: tuple = (4.0, 2.0)  # yaw rate RMS over +-30 s: ship 0.3-0.6, figure-eights 30
    ship_speed_mps: tuple = (18.0, 25.0)  # faster than ships go (fast ferries aside)
    air_speed_mps: tuple = (45.0, 60.0)  # faster than road vehicles and ships
    airspeed_mps: tuple = (10.0, 15.0)  # a pitot reading (the board's SM5651)
    climb_m: tuple = (600.0, 1200.0)  # above the segment's lowest level: cabin pressure, a climb-out
    lift_m: tuple = (0.3, 0.6)  # forks up: above the last rest, and below
    lift_max_m: tuple = (5.0, 10.0)
    switch_cost: float = 6.0  # log-score a state change must earn (windows of 1 s)
    idle_confidence: float = 0.9  # rest inferred from the board idling between segments
    stop_min_s: float = 60.0  # a rest this long is a stop; shorter ones inside a leg are traffic
    merge_max_s: float = 20.0  # a different state shorter than this between two of one mode joins it
    min_state_s: float = 5.0  # a leg of handling or lifting shorter than this joins its neighbour

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class Windows:
    """Per-window features and scores of one segment (trip clock)."""

    t0_s: np.ndarray
    t1_s: np.ndarray
    scores: np.ndarray  # (n, len(MODES))
    speed_mps: np.ndarray
    distance_m: np.ndarray  # cumulative along the segment's track at the window end
    features: dict


def _resampled(p: PlacedSegment) -> tuple[dict, float]:
    """The columns the features need, block-averaged to about 5 Hz."""
    seg = p.segment
    m = int(round(seg.rate_hz / FEATURE_RATE_HZ)) if seg.rate_hz >= 1.5 * FEATURE_RATE_HZ else 1
    fs = seg.rate_hz / m
    n = len(seg) // m * m
    out = {"t_s": p.t_s[m - 1 : n : m]}
    for name in ("acc", "gyro"):
        unit = "mps2" if name == "acc" else "dps"
        v = seg.vector(name, unit)[:n]
        out[name] = v.reshape(-1, m, 3).mean(axis=1) if m > 1 else v
    for name in ("speed_mps", "airspeed_mps", "alt_m", "roll_deg", "pitch_deg", "distance_m", "gps_valid"):
        v = seg.col(name)[:n]
        out[name] = v[m - 1 :: m] if m > 1 else v
    return out, fs


def _unwrapped_deg(angle_deg: np.ndarray) -> np.ndarray:
    """An angle in degrees without its jumps of 360 (upside down the roll flips between +180 and
    -180 deg with noise; a seaway's rolling is the slow swing, not those jumps). NaN kept."""
    out = np.array(angle_deg, float)
    ok = np.isfinite(out)
    out[ok] = np.unwrap(out[ok], period=360.0)
    return out


def _fill(x: np.ndarray) -> np.ndarray:
    ok = np.isfinite(x)
    if ok.all() or not ok.any():
        return np.where(ok, x, 0.0)
    i = np.arange(x.size)
    return np.interp(i, i[ok], x[ok])


@functools.lru_cache(maxsize=16)
def _band_sos(fs: float, band: tuple) -> np.ndarray:
    return signal.butter(2, [band[0] / (fs / 2.0), band[1] / (fs / 2.0)], btype="band", output="sos")


def _band_rms(x: np.ndarray, fs: float, band: tuple, centres: np.ndarray, half: int) -> np.ndarray:
    """RMS over each window of the zero-phase band-passed columns of x (N, k), summed over k."""
    if x.shape[0] < 64 or band[1] >= fs / 2.0 or not np.isfinite(x).any():
        return np.full(centres.size, np.nan)
    y = signal.sosfiltfilt(_band_sos(fs, band), np.stack([_fill(c) for c in x.T], axis=1), axis=0)
    return running_rms(np.sqrt((y * y).sum(axis=1)), centres, half)


def segment_windows(p: PlacedSegment, cfg: MotionConfig) -> Windows | None:
    d, fs = _resampled(p)
    n = d["t_s"].size
    if n < 2:
        return None
    step = max(1, int(round(cfg.window_s * fs)))
    centres = np.arange(step // 2, n, step)
    half = max(1, int(round(cfg.activity_half_s * fs)))
    an = np.linalg.norm(d["acc"], axis=1)
    a_std = running_std(an, centres, half)
    dan = np.concatenate([[np.nan], np.diff(an)])
    a_hf = running_rms(dan, centres, half) / np.sqrt(2.0)
    g_std = np.sqrt(sum(running_std(d["gyro"][:, k], centres, half) ** 2 for k in range(3)))
    speed = running_mean(d["speed_mps"], centres, half)
    airspeed = running_mean(d["airspeed_mps"], centres, half)
    osc_half = max(1, int(round(cfg.osc_half_s * fs)))
    osc = _band_rms(
        np.stack([_unwrapped_deg(d["roll_deg"]), d["pitch_deg"]], axis=1), fs, tuple(cfg.osc_band_hz), centres, osc_half
    )
    alt = running_mean(d["alt_m"], centres, half)
    # height above the lowest level of the segment so far, and above the last quiet window
    with np.errstate(invalid="ignore"):
        low = np.fmin.accumulate(np.where(np.isfinite(alt), alt, np.inf))
    climb = np.where(np.isfinite(low), alt - low, np.nan)
    quiet = ramp(a_std, *cfg.quiet_acc_mps2[::-1], unknown=0.0) * ramp(g_std, *cfg.quiet_gyro_dps[::-1], unknown=0.0)
    ref = np.where(quiet > 0.5, alt, np.nan)
    idx = np.where(np.isfinite(ref), np.arange(ref.size), -1)
    idx = np.maximum.accumulate(idx)
    lift = np.where(idx >= 0, alt - ref[np.maximum(idx, 0)], np.nan)

    act = 1.0 - quiet
    strong = np.maximum(ramp(a_std, *cfg.strong_acc_mps2, unknown=0.0), ramp(g_std, *cfg.strong_gyro_dps, unknown=0.0))
    gps = np.isfinite(speed)
    slow = ramp(speed, *cfg.still_speed_mps[::-1], unknown=1.0)
    walkable = ramp(speed, *cfg.walk_speed_mps[::-1], unknown=1.0)
    fast = ramp(speed, *cfg.vehicle_speed_mps, unknown=0.5)
    vib = ramp(a_hf, *cfg.vibration_mps2, unknown=0.0)
    smooth = ramp(a_hf, *cfg.smooth_mps2[::-1], unknown=0.5)
    yaw = running_rms(d["gyro"][:, 2] - np.nanmedian(d["gyro"][:, 2]), centres, osc_half)
    rolling = ramp(osc, *cfg.osc_deg, unknown=0.0) * ramp(yaw, *cfg.calm_yaw_dps, unknown=1.0)
    air = np.maximum.reduce(
        [
            ramp(speed, *cfg.air_speed_mps, unknown=0.0),
            ramp(airspeed, *cfg.airspeed_mps, unknown=0.0),
            ramp(climb, *cfg.climb_m, unknown=0.0) * np.where(gps, ramp(speed, 20.0, 30.0), 1.0),
        ]
    )
    lifted_h = ramp(lift, *cfg.lift_m, unknown=0.0) * ramp(np.abs(lift), *cfg.lift_max_m[::-1], unknown=0.0)

    s = np.zeros((centres.size, len(MODES)))
    s[:, 0] = quiet * slow
    s[:, 1] = act * strong * walkable
    s[:, 2] = act * (1.0 - strong) * lifted_h * walkable * (1.0 - rolling)
    # a road vehicle: moving at vehicle speed without a seaway's roll; without GPS its vibration
    road_moving = np.where(gps, fast, vib)
    s[:, 3] = act * (1.0 - strong) * road_moving * (1.0 - rolling) * (1.0 - air) * (1.0 - 0.7 * lifted_h)
    ship_speed = np.where(gps, ramp(speed, 0.3, 1.0) * ramp(speed, *cfg.ship_speed_mps[::-1]), 1.0)
    s[:, 4] = act * (1.0 - strong) * rolling * smooth * ship_speed * (1.0 - air)
    s[:, 5] = act * air

    t = d["t_s"]
    dt = 1.0 / fs
    ends = np.minimum(centres + (step - step // 2), n) - 1
    t1 = t[ends]
    t0 = np.concatenate([[t[0] - dt], t1[:-1]])
    feats = {
        "a_std": a_std,
        "a_hf": a_hf,
        "g_std": g_std,
        "speed": speed,
        "airspeed": airspeed,
        "osc": osc,
        "yaw": yaw,
        "alt": alt,
        "climb": climb,
        "lift": lift,
    }
    return Windows(t0, t1, s, speed, d["distance_m"][ends], feats)


@dataclass
class _Run:
    mode: str
    start_s: float
    end_s: float
    conf_sum: float  # confidence integrated over time (confidence x seconds)
    recorded_s: float
    distance_m: float
    speeds: list  # arrays of window speeds
    has_track: bool

    def absorb(self, other: _Run) -> None:
        self.start_s = min(self.start_s, other.start_s)
        self.end_s = max(self.end_s, other.end_s)
        self.conf_sum += other.conf_sum
        self.recorded_s += other.recorded_s
        self.distance_m += other.distance_m
        self.speeds += other.speeds
        self.has_track = self.has_track or other.has_track

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s


def _runs_of(w: Windows, path: np.ndarray) -> list[_Run]:
    norm = w.scores / np.maximum(w.scores.sum(axis=1, keepdims=True), 1e-9)
    out = []
    change = np.flatnonzero(np.diff(path)) + 1
    for a, b in zip(np.concatenate([[0], change]), np.concatenate([change, [path.size]])):
        k = int(path[a])
        dur = w.t1_s[b - 1] - w.t0_s[a]
        conf = float(norm[a:b, k].mean())
        dist = w.distance_m[b - 1] - (w.distance_m[a - 1] if a > 0 else w.distance_m[a])
        has = bool(np.isfinite(dist))
        out.append(
            _Run(
                MODES[k],
                float(w.t0_s[a]),
                float(w.t1_s[b - 1]),
                conf * dur,
                dur,
                float(dist) if has else 0.0,
                [w.speed_mps[a:b]],
                has,
            )
        )
    return out


def _merge_same(runs: list[_Run]) -> list[_Run]:
    out: list[_Run] = []
    for r in runs:
        if out and out[-1].mode == r.mode and r.start_s - out[-1].end_s < 1e-6 + 1.0:
            out[-1].absorb(r)
        else:
            out.append(r)
    return out


def state_runs(trip: Trip, cfg: MotionConfig = MotionConfig()) -> list[_Run]:
    """The Viterbi path of every segment, with the idle spans as rest, in time order."""
    runs: list[_Run] = []
    pieces = []
    for p in trip.segments:
        w = segment_windows(p, cfg)
        if w is not None:
            pieces.append((w.t0_s[0], "seg", w))
    for span in trip.idle:
        pieces.append((span.start_s, "idle", span))
    pieces.sort(key=lambda x: x[0])
    for _, kind, obj in pieces:
        if kind == "idle":
            dur = obj.duration_s
            runs.append(_Run("rest", obj.start_s, obj.end_s, cfg.idle_confidence * dur, 0.0, 0.0, [], False))
        else:
            ll = np.log(obj.scores + 0.02)
            runs.extend(_runs_of(obj, viterbi(ll, cfg.switch_cost)))
    return _merge_same(runs)


def _absorb_short(runs: list[_Run], cfg: MotionConfig) -> list[_Run]:
    """Legs from state runs: interruptions of a leg are part of it.

    1. Between two runs of one mode, a rest shorter than a stop (traffic, lining up) or any
       other state shorter than `merge_max_s` (a bump read as handling) joins them.
    2. Between stops, a block of vehicle runs that flew (30 s of air or more) is all air: the
       taxi and the take-off and landing rolls belong to the flight.
    3. What is left shorter than `merge_max_s` beside a vehicle leg joins the longer neighbour;
       a handling or lifting leg shorter than `min_state_s` joins its moving neighbour.
    """
    runs = [r for r in runs]
    changed = True
    while changed:
        changed = False
        for i in range(1, len(runs) - 1):
            a, r, b = runs[i - 1], runs[i], runs[i + 1]
            if a.mode != b.mode:
                continue
            if r.mode == "rest" and a.mode not in VEHICLES + ("handled", "lifted"):
                continue
            limit = cfg.stop_min_s if r.mode == "rest" else cfg.merge_max_s
            if r.duration_s < limit:
                a.absorb(r)
                a.absorb(b)
                del runs[i : i + 2]
                changed = True
                break
    stop = [r.mode == "rest" and r.duration_s >= cfg.stop_min_s for r in runs]
    i = 0
    while i < len(runs):
        j = i
        while j < len(runs) and not stop[j]:
            j += 1
        block = runs[i:j]
        if sum(r.duration_s for r in block if r.mode == "air") >= 30.0:
            for r in block:
                if r.mode in ("road", "ship") or r.duration_s < cfg.stop_min_s:
                    r.mode = "air"
        i = j + 1
    runs = _merge_same(runs)
    changed = True
    while changed and len(runs) > 1:
        changed = False
        for i, r in enumerate(runs):
            if r.mode in VEHICLES:
                continue
            nb = [runs[j] for j in (i - 1, i + 1) if 0 <= j < len(runs)]
            vehicles = [x for x in nb if x.mode in VEHICLES]
            moving = [x for x in nb if x.mode != "rest"]
            if (
                r.duration_s < cfg.merge_max_s
                and vehicles
                and not (r.mode == "rest" and r.duration_s >= 2.0 and len(vehicles) < 2)
            ):
                host = max(vehicles, key=lambda x: x.duration_s)
            elif r.mode != "rest" and r.duration_s < cfg.min_state_s and nb:
                host = max(moving or nb, key=lambda x: x.duration_s)  # a blip of lifting while handled
            else:
                continue
            host.absorb(r)
            del runs[i]
            runs = _merge_same(runs)
            changed = True
            break
    return runs


def to_periods(runs: list[_Run], trip: Trip) -> list[MotionPeriod]:
    out = []
    for r in runs:
        sp = np.concatenate([np.asarray(s, float) for s in r.speeds]) if r.speeds else np.zeros(0)
        sp = sp[np.isfinite(sp)]
        dur = max(r.duration_s, 1e-9)
        dist = r.distance_m if r.has_track else float("nan")
        if r.has_track:
            mean = dist / dur
        else:
            mean = float(sp.mean()) if sp.size else float("nan")
        mx = float(sp.max()) if sp.size else float("nan")
        if r.mode == "rest":
            mean = 0.0 if not sp.size else mean
        utc = trip.utc_ms([r.start_s, r.end_s])
        out.append(
            MotionPeriod(
                r.mode,
                r.start_s,
                r.end_s,
                r.duration_s,
                dist,
                mean,
                mx,
                min(1.0, r.conf_sum / dur),
                min(1.0, r.recorded_s / dur),
                None if not np.isfinite(utc[0]) else float(utc[0]),
                None if not np.isfinite(utc[1]) else float(utc[1]),
            )
        )
    return out


def motion(trip: Trip, cfg: MotionConfig = MotionConfig()) -> tuple[list[MotionPeriod], list[MotionPeriod]]:
    """(states, legs) over the whole trip."""
    runs = state_runs(trip, cfg)
    states = to_periods([_copy(r) for r in runs], trip)
    legs = to_periods(_absorb_short([_copy(r) for r in runs], cfg), trip)
    return states, legs


def _copy(r: _Run) -> _Run:
    return _Run(r.mode, r.start_s, r.end_s, r.conf_sum, r.recorded_s, r.distance_m, list(r.speeds), r.has_track)
