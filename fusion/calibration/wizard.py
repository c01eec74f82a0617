"""The guided calibration session on a live board: which part is asked for, and whether the
board does it (six faces, a turn about each axis, a tumble), from the live samples.

`CalibrationGuide` takes nominal SI samples as they arrive (`feed`) and keeps the session's
state: the step asked for, a message when the board is not doing it (wrong face, still moving,
tilted too far, turned about the wrong axis or not a whole turn), each face's static window,
each turn, and the magnetometer's coverage of the field sphere. It only guides: the fit is
`calibrate_segments` over the whole session, the same code as `mrec calibrate`, so what the
guide asks for is what `find_session` needs (still periods of >= 2 s, whole turns between them).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fusion.calibration.faces import face_axis, face_of

FACE_ORDER: tuple[str, ...] = ("z_up", "z_down", "x_up", "x_down", "y_up", "y_down")
TURN_AXES = "xyz"
HOLD_S = 3.0  # a face is recorded once it has been still and level this long
STILL_WINDOW_S = 1.0  # the window stillness and the face are judged on
REST_S = 2.5  # still this long before and after a turn (find_session's still periods are >= 2 s)
MAX_TILT_DEG = 5.0  # nominal readings: the parts' own misalignment (~1 deg) stays under it; the fit checks the rest
WRONG_FACE_DEG = 45.0  # further than this from the asked axis: another face is down
ACC_SPREAD_MPS2 = 0.08  # windowed spread above this: moving (the ADIS16209's noise is ~0.02)
GYRO_SPREAD_RPS = np.deg2rad(1.0)
GYRO_RATE_RPS = np.deg2rad(5.0)  # uncalibrated bias is up to ~3 deg/s; above this it turns
TURN_TOLERANCE = 0.15  # a whole turn within 15 % (find_session's rotation_tolerance)
TURN_OFF_AXIS = 0.25  # the other axes carry less than this share of the turn
TURN_MIN_DEG = 30.0  # less than this is a bump, not an attempted turn
COVERAGE_BINS_HIT = 0.85  # share of the sphere's directions the tumble must reach
COVERAGE_MIN_PER_BIN = 2


def _sphere_bins() -> np.ndarray:
    """The 26 directions of a cube's faces, edges and corners (unit vectors): the field
    sphere's coverage is counted on the nearest of them."""
    v = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)])
    return v / np.linalg.norm(v, axis=1, keepdims=True)


SPHERE_BINS = _sphere_bins()


def axis_label(face: str) -> str:
    """ "x_up" -> "+X" (the axis that points up); the face that lies down is the opposite one."""
    k, sign = face_axis(face)
    return f"{'+' if sign > 0 else '-'}{'XYZ'[k]}"


@dataclass
class Step:
    kind: str  # "face" | "turn" | "tumble"
    target: str  # face name, axis letter, or "mag"
    done: bool = False
    window: tuple[int, int] | None = None  # sample range [start, stop) recorded for it
    detail: dict = field(default_factory=dict)  # tilt of a face, integral of a turn, coverage

    def as_dict(self) -> dict:
        return {"kind": self.kind, "target": self.target, "done": self.done, "window": self.window, **self.detail}


class CalibrationGuide:
    """The session's state, fed sample by sample (in batches) with nominal SI readings."""

    def __init__(self, rate_hz: float):
        self.rate_hz = float(rate_hz)
        self.steps = [Step("face", f) for f in FACE_ORDER]
        self.steps += [Step("turn", a) for a in TURN_AXES] + [Step("tumble", "mag")]
        self.n = 0  # samples fed
        self._acc: list[np.ndarray] = []
        self._gyro: list[np.ndarray] = []
        self.message: str | None = None  # what the board does wrong now, in words
        self.problem: str | None = None  # its code: moving | wrong_face | tilted | wrong_axis | not_whole_turn
        self.up: list[float] | None = None  # the measured up direction in body axes (nominal), last window
        self.face_now: str | None = None
        self.tilt_deg: float | None = None  # from the asked face (face steps), or from the nearest face
        self.still = False
        self.hold_s = 0.0
        self._hold_from: int | None = None
        self._turn_phase = "rest"  # rest (waiting for REST_S still) | ready | turning | settling
        self._still_run = 0  # consecutive still samples
        self._turn_bias = np.zeros(3)
        self._turn_integral = np.zeros(3)
        self._turn_start = 0
        self._mag: list[np.ndarray] = []
        self.coverage = np.zeros(len(SPHERE_BINS), dtype=int)

    # ------------------------------------------------------------ state

    @property
    def current(self) -> Step | None:
        return next((s for s in self.steps if not s.done), None)

    @property
    def complete(self) -> bool:
        return self.current is None

    def state(self) -> dict:
        cur = self.current
        return {
            "step": None if cur is None else cur.as_dict(),
            "step_index": None if cur is None else self.steps.index(cur),
            "steps": [s.as_dict() for s in self.steps],
            "complete": self.complete,
            "message": self.message,
            "problem": self.problem,
            "still": self.still,
            "up": self.up,
            "face_now": self.face_now,
            "tilt_deg": self.tilt_deg,
            "hold_s": round(self.hold_s, 2),
            "hold_needed_s": HOLD_S,
            "turn_phase": self._turn_phase if cur is not None and cur.kind == "turn" else None,
            "coverage": {
                "bins": SPHERE_BINS.round(4).tolist(),
                "counts": self.coverage.tolist(),
                "fraction": self.coverage_fraction(),
                "needed": COVERAGE_BINS_HIT,
            },
        }

    def coverage_fraction(self) -> float:
        return float(np.mean(self.coverage >= COVERAGE_MIN_PER_BIN))

    # ------------------------------------------------------------ feeding

    def feed(self, acc_mps2: np.ndarray, gyro_rps: np.ndarray, mag_ut: np.ndarray) -> None:
        """New samples, in order (n, 3) each; NaN rows (overflowed parts) are skipped by the tests."""
        acc = np.asarray(acc_mps2, dtype=np.float64).reshape(-1, 3)
        gyro = np.asarray(gyro_rps, dtype=np.float64).reshape(-1, 3)
        mag = np.asarray(mag_ut, dtype=np.float64).reshape(-1, 3)
        for i in range(acc.shape[0]):
            self._acc.append(acc[i])
            self._gyro.append(gyro[i])
            keep = int(max(3, round(STILL_WINDOW_S * self.rate_hz)))
            del self._acc[:-keep], self._gyro[:-keep]
            self.n += 1
            self._judge_window()
            step = self.current
            if step is None:
                continue
            if step.kind == "face":
                self._face_step(step)
            elif step.kind == "turn":
                self._turn_step(step, gyro[i])
            else:
                self._tumble_step(step, mag[i])

    def _judge_window(self) -> None:
        a, g = np.array(self._acc), np.array(self._gyro)
        if a.shape[0] < 3 or not np.isfinite(a).all() or not np.isfinite(g).all():
            self.still = False
            return
        spread_a = float(np.sqrt(a.var(axis=0).sum()))
        spread_g = float(np.sqrt(g.var(axis=0).sum()))
        rate = float(np.linalg.norm(g.mean(axis=0)))
        self.still = spread_a <= ACC_SPREAD_MPS2 and spread_g <= GYRO_SPREAD_RPS and rate <= GYRO_RATE_RPS
        mean = a.mean(axis=0)
        norm = float(np.linalg.norm(mean))
        self.up = (mean / norm).round(4).tolist() if norm > 0 else None
        self.face_now = face_of(mean) if norm > 0 else None
        if self.face_now is not None:
            self.tilt_deg = round(_angle_to_face(mean, self.face_now), 2)
        self._still_run = self._still_run + 1 if self.still else 0

    def _say(self, problem: str | None, message: str | None) -> None:
        self.problem, self.message = problem, message

    def _face_step(self, step: Step) -> None:
        mean = np.array(self._acc).mean(axis=0)
        tilt = _angle_to_face(mean, step.target)
        self.tilt_deg = round(tilt, 2)
        want = axis_label(step.target)
        if tilt > WRONG_FACE_DEG:
            self._reset_hold()
            now = axis_label(self.face_now) if self.face_now else "?"
            self._say("wrong_face", f"wrong face: {now} is up; turn the board so that {want} points up")
        elif not self.still:
            self._reset_hold()
            self._say("moving", "still moving: hold the board still on its face")
        elif tilt > MAX_TILT_DEG:
            self._reset_hold()
            self._say(
                "tilted", f"tilted {tilt:.1f} deg from level: set it flat on its face (at most {MAX_TILT_DEG:g} deg)"
            )
        else:
            self._say(None, None)
            if self._hold_from is None:
                self._hold_from = self.n - 1
            self.hold_s = (self.n - self._hold_from) / self.rate_hz
            if self.hold_s >= HOLD_S:
                step.done = True
                step.window = (self._hold_from, self.n)
                step.detail = {"tilt_deg": round(tilt, 2), "duration_s": round(self.hold_s, 2)}
                self._reset_hold()

    def _reset_hold(self) -> None:
        self._hold_from = None
        self.hold_s = 0.0

    def _turn_step(self, step: Step, gyro: np.ndarray) -> None:
        need = int(round(REST_S * self.rate_hz))
        dt = 1.0 / self.rate_hz
        if self._turn_phase in ("rest", "ready"):
            if self.still and self._still_run >= need:
                if self._turn_phase == "rest":
                    self._say(None, None)
                self._turn_phase = "ready"
                self._turn_bias = np.array(self._gyro).mean(axis=0)
            elif self._turn_phase == "ready" and not self.still:
                self._turn_phase = "turning"
                self._turn_start = self.n - 1
                # the turn began within the window (still until the last sample): integrate all of
                # it, its still samples add nothing once the bias is removed
                self._turn_integral = (np.array(self._gyro) - self._turn_bias).sum(axis=0) * dt
        elif self._turn_phase == "turning":
            self._turn_integral = self._turn_integral + (gyro - self._turn_bias) * dt
            if self.still and self._still_run >= need:
                self._judge_turn(step)

    def _judge_turn(self, step: Step) -> None:
        integral = np.degrees(self._turn_integral)
        k = int(np.argmax(np.abs(integral)))
        main = float(abs(integral[k]))
        want = TURN_AXES.index(step.target)
        turns = round(main / 360.0)
        off = float(np.linalg.norm(np.delete(integral, k)))
        self._turn_phase = "ready"  # the rest after this turn is the rest before the next
        self._turn_bias = np.array(self._gyro).mean(axis=0)
        if main < TURN_MIN_DEG:
            self._say(
                "not_whole_turn", f"moved but hardly turned ({main:.0f} deg): turn it once about {step.target.upper()}"
            )
            return
        if k != want or off > TURN_OFF_AXIS * main:
            self._say(
                "wrong_axis",
                f"turned about {'XYZ'[k]}, not {step.target.upper()}: keep {step.target.upper()} still as the axis and turn once",
            )
            return
        if turns < 1 or abs(main - 360.0 * turns) > TURN_TOLERANCE * 360.0:
            self._say(
                "not_whole_turn", f"turned {main:.0f} deg about {step.target.upper()}: turn a whole turn (360 deg)"
            )
            return
        step.done = True
        step.window = (self._turn_start, self.n)
        step.detail = {"integral_deg": integral.round(2).tolist(), "turns": int(np.sign(integral[k]) * turns)}
        self._say(None, None)
        nxt = self.current
        if nxt is not None and nxt.kind == "turn":
            self._turn_phase = "ready"

    def _tumble_step(self, step: Step, mag: np.ndarray) -> None:
        if np.isfinite(mag).all():
            self._mag.append(mag)
        if len(self._mag) < 10:
            self._say(None, None)
            return
        m = np.array(self._mag)
        if len(self._mag) % max(1, int(self.rate_hz // 5)) == 0 or len(self._mag) == 10:
            center = 0.5 * (m.max(axis=0) + m.min(axis=0))  # hard iron, roughly: enough to bin directions
            d = m - center
            norm = np.linalg.norm(d, axis=1, keepdims=True)
            u = d[norm[:, 0] > 0] / norm[norm[:, 0] > 0]
            nearest = np.argmax(u @ SPHERE_BINS.T, axis=1)
            self.coverage = np.bincount(nearest, minlength=len(SPHERE_BINS))
        if self.coverage_fraction() >= COVERAGE_BINS_HIT and self.still:
            step.done = True
            step.window = (self.n - len(self._mag), self.n)
            step.detail = {"coverage": round(self.coverage_fraction(), 3), "samples": len(self._mag)}
            self._say(None, None)
        elif self.still and len(self._mag) > 3 * self.rate_hz:
            self._say(
                "coverage", f"turn it through more directions: {self.coverage_fraction():.0%} of the sphere so far"
            )
        else:
            self._say(None, None)


def _angle_to_face(mean: np.ndarray, face: str) -> float:
    k, sign = face_axis(face)
    norm = float(np.linalg.norm(mean))
    cos = sign * mean[k] / norm if norm > 0 else -1.0
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
