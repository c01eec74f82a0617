"""A board on a bench that a test (or a person at `mrec board --pty --posed`) poses and turns.

`BenchBoard` is a `SimulatedBoard` whose live stream follows commands instead of a scripted
minute: `pose(face="+x", tilt_deg=3)` sets it down with its +X axis up, `turn(axis="z",
rate_dps=90, turns=1)` turns it about one of its own axes, `shake(duration_s=3)` moves it
about, `tumble(duration_s=30)` turns it through every orientation (for the magnetometer).
Commands queue and run one after the other on the stream's clock (they wait while the board
does not stream); `wait_motion()` waits until the queue has played out. The sensors follow
the attitude through the board's true errors (`simulator.mems.BoardErrors`: J and E of each
part, biases, noise, quantisation), so a calibration fitted from the stream can be checked
against `true_errors`.

The environment (gravity, the WMM field, pressure, temperature, GPS at Taiyuan) comes from
`PhysicalTruth` of a board standing still; the attitude, the body rate (central differences
of the attitude, exact to O(h^2)), the specific force and the field in body axes are the
pose's.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from simulator.board import SimulatedBoard, live_row
from simulator.environment import EARTH_RATE_RPS
from simulator.events import smoothstep
from simulator.gps import GpsErrorModel, fix_times_s, simulate_fixes
from simulator.mems import BoardErrors, SensorModel
from simulator.motion import MotionBuilder
from simulator.scenarios import TAIYUAN, _utc_ms
from simulator.simulation import oversampling, run_records
from simulator.truth import PhysicalTruth

CHUNK_S = 0.2  # records are made this far ahead of the stream: a command acts within it
ENV_SPAN_S = 6 * 3600.0  # the still environment's trajectory; the stream's clock wraps on it
RATE_STEP_S = 1e-4  # half the step of the central difference for the body rate
GPS_LATENCY_S = 0.12  # a fix reaches the board this long after its UTC second
MOVE_S = 1.5  # a pose change takes this long (smooth: zero rate at both ends)
PEAK_FACTOR = 1.875  # peak rate of the quintic smoothstep over its mean rate

# Which rotation (body -> N-W-Up) puts each body axis up; face names as in fusion.calibration.FACES.
_FACE_ROTVEC = {
    "z_up": (0.0, 0.0, 0.0),
    "z_down": (np.pi, 0.0, 0.0),
    "x_up": (0.0, -np.pi / 2, 0.0),
    "x_down": (0.0, np.pi / 2, 0.0),
    "y_up": (np.pi / 2, 0.0, 0.0),
    "y_down": (-np.pi / 2, 0.0, 0.0),
}
_AXES = "xyz"


def face_name(face: str) -> str:
    """ "+x" / "x_up" -> "x_up"; "-z" / "z_down" -> "z_down" (the axis that points up)."""
    f = str(face).strip().lower()
    if f in _FACE_ROTVEC:
        return f
    if len(f) == 2 and f[0] in "+-" and f[1] in _AXES:
        return f"{f[1]}_{'up' if f[0] == '+' else 'down'}"
    raise ValueError(f"unknown face {face!r}: one of +x -x +y -y +z -z (the axis that points up)")


def face_attitude(face: str, heading_deg: float = 0.0, tilt_deg: float = 0.0, tilt_toward_deg: float = 0.0):
    """Body -> N-W-Up rotation with `face` up, turned by heading about the vertical, then tilted
    by tilt_deg about a horizontal axis (toward tilt_toward_deg from north)."""
    base = Rotation.from_rotvec(_FACE_ROTVEC[face_name(face)])
    yaw = Rotation.from_rotvec([0.0, 0.0, np.deg2rad(heading_deg)])
    a = np.deg2rad(tilt_toward_deg)
    tilt = Rotation.from_rotvec(np.deg2rad(tilt_deg) * np.array([np.cos(a), np.sin(a), 0.0]))
    return tilt * yaw * base


# The n-th tumble's pitch and roll are about the body axes turned by the n-th grip.
TUMBLE_GRIPS = (
    Rotation.identity(),
    Rotation.from_euler("x", 90, degrees=True),
    Rotation.from_euler("y", 90, degrees=True),
    Rotation.from_euler("xy", [45, 45], degrees=True),
)


@dataclass
class _Motion:
    """One queued motion: [t0, t0 + duration) on the stream's clock, from attitude `start`."""

    kind: str
    duration_s: float
    attitude: Callable[[np.ndarray], Rotation]  # tau (s since t0) -> attitude
    accel_nwu: Callable[[np.ndarray], np.ndarray] | None = None  # tau -> (n, 3) m/s^2
    t0: float = 0.0
    end: Rotation | None = None


class BenchBoard(SimulatedBoard):
    """A SimulatedBoard on a bench: its live stream is posed and turned on command."""

    def __init__(self, serial_or_scenario=None, /, *, face: str = "+z", heading_deg: float = 20.0, **kwargs):
        kwargs.setdefault("scenario", "calibration-cube")
        super().__init__(serial_or_scenario, **kwargs)
        self.live_motion = "posed"
        self.true_errors = BoardErrors.for_board(self.board_serial, self.seed + 1000)
        self._cv = threading.Condition()
        self._clock_s = 0.0  # the stream's clock: seconds of records produced so far
        self._made_s = 0.0  # records are computed up to here (a new motion starts after them)
        self._queue: list[_Motion] = []  # queued or running, in order
        self._attitude = face_attitude(face, heading_deg)  # at the end of everything queued
        self._heading_deg = float(heading_deg)
        self._env: PhysicalTruth | None = None
        self._sensor_state = None
        self._rng = np.random.default_rng([self.seed & 0xFFFFFFFF, self.board_serial & 0xFFFFFFFF, 91])
        self._gps_rng = np.random.default_rng([self.seed & 0xFFFFFFFF, 92])
        self._gps_state: dict = {}
        self._base_utc_ms = _utc_ms(2026, 12, 13, 1, 0, 0, 250)
        self._tumbles = 0  # each tumble is held another way, as a person's next one would be

    # ------------------------------------------------------------ commands

    def _append(self, motion: _Motion) -> float:
        with self._cv:
            last = self._queue[-1] if self._queue else None
            motion.t0 = max(self._made_s, last.t0 + last.duration_s) if last else self._made_s
            motion.end = motion.attitude(np.array([motion.duration_s]))[0]
            self._attitude = motion.end
            self._queue.append(motion)
            self._cv.notify_all()
            return motion.t0 + motion.duration_s

    def pose(
        self, face: str = "+z", *, tilt_deg: float = 0.0, heading_deg: float | None = None, move_s: float = MOVE_S
    ) -> float:
        """Set the board down with `face` up ("+x", "-y", or "x_up"), tilted by tilt_deg; the
        move takes move_s. Returns the stream time at which it lies still."""
        heading = self._heading_deg if heading_deg is None else float(heading_deg)
        with self._cv:
            start = self._attitude
        target = face_attitude(face, heading, tilt_deg, tilt_toward_deg=35.0)
        step = (start.inv() * target).as_rotvec()

        def attitude(tau):
            s = smoothstep(np.asarray(tau) / move_s)
            return start * Rotation.from_rotvec(s[:, None] * step[None, :])

        return self._append(_Motion("pose", move_s, attitude))

    def turn(self, axis: str = "z", *, rate_dps: float = 90.0, turns: float = 1.0) -> float:
        """Turn about the board's own axis ("x", "-y", ...) by `turns` whole turns, smoothly,
        peaking at rate_dps; the board ends where it started."""
        ax = str(axis).strip().lower()
        sign = -1.0 if ax.startswith("-") else 1.0
        ax = ax.lstrip("+-")
        if ax not in _AXES or rate_dps <= 0 or turns == 0:
            raise ValueError("turn(axis='x'|'y'|'z' (or '-x'...), rate_dps > 0, turns != 0)")
        total = np.deg2rad(360.0 * float(turns)) * sign
        duration = PEAK_FACTOR * abs(np.rad2deg(total)) / float(rate_dps)
        unit = np.eye(3)[_AXES.index(ax)]
        with self._cv:
            start = self._attitude

        def attitude(tau):
            theta = total * smoothstep(np.asarray(tau) / duration)
            return start * Rotation.from_rotvec(theta[:, None] * unit[None, :])

        return self._append(_Motion("turn", duration, attitude))

    def shake(self, duration_s: float = 3.0, *, amplitude_deg: float = 8.0, accel_mps2: float = 3.0) -> float:
        """Move the board about (a few hertz of wobble and push) and set it back as it was."""
        d = float(duration_s)
        with self._cv:
            start = self._attitude
        amp = np.deg2rad(amplitude_deg)

        def env(tau):
            return np.sin(np.pi * np.clip(np.asarray(tau) / d, 0.0, 1.0)) ** 2

        def attitude(tau):
            tau = np.asarray(tau)
            e = env(tau)[:, None] * amp
            wob = np.stack(
                [
                    np.sin(2 * np.pi * 2.3 * tau),
                    np.sin(2 * np.pi * 3.1 * tau + 1.0),
                    np.sin(2 * np.pi * 1.7 * tau + 2.0),
                ],
                axis=1,
            )
            return start * Rotation.from_rotvec(e * wob)

        def accel(tau):
            tau = np.asarray(tau)
            push = np.stack(
                [
                    np.sin(2 * np.pi * 2.7 * tau),
                    np.sin(2 * np.pi * 3.3 * tau + 0.5),
                    np.sin(2 * np.pi * 2.1 * tau + 1.5),
                ],
                axis=1,
            )
            return env(tau)[:, None] * accel_mps2 * push

        return self._append(_Motion("shake", d, attitude, accel))

    def tumble(self, duration_s: float = 30.0) -> float:
        """Turn the board through (nearly) every orientation and back: two turns about the
        vertical while it pitches by up to 80 deg and rolls by up to 170 deg, about axes that
        change from one tumble to the next (`TUMBLE_GRIPS`), so a second tumble fills what the
        first missed."""
        d = float(duration_s)
        with self._cv:
            start = self._attitude
            grip = TUMBLE_GRIPS[self._tumbles % len(TUMBLE_GRIPS)]
            self._tumbles += 1

        def attitude(tau):
            tau = np.asarray(tau)
            e = smoothstep(tau / 4.0) * smoothstep((d - tau) / 4.0)
            yaw = np.deg2rad(720.0) * smoothstep(tau / d)
            pitch = e * np.deg2rad(80.0) * np.sin(2 * np.pi * tau / (d / 3.3))
            roll = e * np.deg2rad(170.0) * np.sin(2 * np.pi * tau / (d / 2.1))
            z = Rotation.from_rotvec(np.stack([0 * tau, 0 * tau, yaw], axis=1))
            y = Rotation.from_rotvec(np.stack([0 * tau, pitch, 0 * tau], axis=1))
            x = Rotation.from_rotvec(np.stack([roll, 0 * tau, 0 * tau], axis=1))
            return z * start * grip * y * x * grip.inv()

        return self._append(_Motion("tumble", d, attitude))

    def wait_motion(self, timeout: float | None = None) -> bool:
        """Wait until every queued motion has been streamed (the board lies still again)."""
        with self._cv:
            return self._cv.wait_for(lambda: not self._queue, timeout)

    @property
    def clock_s(self) -> float:
        """Seconds of records the stream has produced (the clock motions run on)."""
        return self._clock_s

    @property
    def moving(self) -> bool:
        with self._cv:
            return bool(self._queue)

    # ------------------------------------------------------------ the physics

    def _environment(self) -> PhysicalTruth:
        if self._env is None:
            mb = MotionBuilder(*TAIYUAN, self._base_utc_ms, np.random.default_rng(self.seed), temp_c=23.0)
            mb.still(ENV_SPAN_S + 60.0)
            self._env = PhysicalTruth(mb.build())
        return self._env

    def attitude_at(self, t_s: np.ndarray) -> Rotation:
        """The board's attitude (body -> N-W-Up) at stream times t_s (for tests)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        with self._cv:
            queue = list(self._queue)
            rest = self._attitude
        quats = np.tile(rest.as_quat(), (t.size, 1))
        done = np.zeros(t.size, dtype=bool)
        for m in queue:
            inside = ~done & (t < m.t0 + m.duration_s)
            before = inside & (t < m.t0)
            if before.any():  # before the first queued motion: where that motion starts
                quats[before] = m.attitude(np.zeros(int(before.sum()))).as_quat()
            during = inside & ~before
            if during.any():
                quats[during] = m.attitude(t[during] - m.t0).as_quat()
            done |= inside
        return Rotation.from_quat(quats)

    def _accel_at(self, t: np.ndarray) -> np.ndarray:
        with self._cv:
            queue = list(self._queue)
        a = np.zeros((t.size, 3))
        for m in queue:
            if m.accel_nwu is None:
                continue
            inside = (t >= m.t0) & (t < m.t0 + m.duration_s)
            if inside.any():
                a[inside] = m.accel_nwu(t[inside] - m.t0)
        return a

    def truth_at(self, t_s) -> dict:
        """PhysicalTruth.at() for the posed board at stream times t_s (seconds)."""
        t = np.asarray(t_s, dtype=np.float64)
        phys = self._environment().at(np.mod(t, ENV_SPAN_S))
        att = self.attitude_at(t)
        h = RATE_STEP_S
        rate = (self.attitude_at(t - h).inv() * self.attitude_at(t + h)).as_rotvec() / (2 * h)
        R = att.inv().as_matrix()  # v_body = R v_nwu (eq. (4))
        lat = np.deg2rad(phys["lat_deg"])
        earth = EARTH_RATE_RPS * np.stack([np.cos(lat), np.zeros_like(lat), np.sin(lat)], axis=1)
        f_nwu = self._accel_at(t)
        f_nwu[:, 2] += phys["gravity_mps2"]
        phys["R"] = R
        phys["gyro_rps"] = rate
        phys["inertial_rate_rps"] = rate + np.einsum("nij,nj->ni", R, earth)
        phys["specific_force_mps2"] = np.einsum("nij,nj->ni", R, f_nwu)
        phys["mag_ut"] = np.einsum("nij,nj->ni", R, phys["mag_earth_nwu_ut"])
        phys["t_s"] = t
        return phys

    # ------------------------------------------------------------ the stream

    def live_records(self, rate_hz: float, *, start_tick: int = 0) -> Iterator[tuple]:
        """Endless (sensor record, GPS record or None, NMEA sentences), following the commands."""
        rate = float(rate_hz)
        if not (1.0 <= rate <= 100.0):
            raise ValueError(f"live rate must be within 1..100 Hz, got {rate_hz}")
        sensors = SensorModel(self.true_errors, self._rng, rate * oversampling(rate))
        if self._sensor_state is not None:
            sensors.state = self._sensor_state
        self._sensor_state = sensors.state
        n = max(1, int(round(CHUNK_S * rate)))
        model = GpsErrorModel()
        tick = int(start_tick)
        board = self

        class _Clocked:  # run_records asks at(t) with t = ticks / rate: shift it onto the stream clock
            def __init__(self, t0: float):
                self.t0 = t0

            def at(self, t):
                return board.truth_at(self.t0 + np.asarray(t))

        while True:
            with self._cv:
                t0 = self._clock_s
                self._made_s = t0 + n / rate
            records, _, _ = run_records(_Clocked(t0), sensors, rate, 1, n, keep_truth=False)
            t_rec = t0 + np.arange(1, n + 1) / rate
            utc_at_0 = self._base_utc_ms
            fix_t = t0 + fix_times_s(utc_at_0 + int(round(t0 * 1000)), n / rate + 1e-9)
            fix_t = fix_t[(fix_t > t0 - GPS_LATENCY_S) & (fix_t <= t0 + n / rate - GPS_LATENCY_S)]
            at_row: dict[int, np.void] = {}
            if fix_t.size:
                env = self._environment().at(np.mod(fix_t, ENV_SPAN_S))
                wrap_ms = int(round((fix_t[0] - np.mod(fix_t[0], ENV_SPAN_S)) * 1000))
                fixes = simulate_fixes(env, utc_at_0 + wrap_ms, rate, self._gps_rng, model, state=self._gps_state)
                for ft, g in zip(fix_t, fixes):
                    row = int(np.searchsorted(t_rec, ft + GPS_LATENCY_S))
                    if row < n:
                        at_row.setdefault(row, g)
            for i in range(n):
                with self._cv:
                    self._clock_s = float(t_rec[i])
                    while self._queue and self._queue[0].t0 + self._queue[0].duration_s <= self._clock_s:
                        self._queue.pop(0)
                    self._cv.notify_all()
                yield live_row(records[i], tick, at_row.get(i))
                tick += 1
