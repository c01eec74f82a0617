"""The calibration wizard's guide (fusion/calibration/wizard.py) on the bench board's stream,
without a server: each part is asked in turn, each mistake gets its message, and the session it
guides fits (by calibrate_segments, as the wizard does) within 2e-3 of the true J on boards
the guide was not written against. A face held off level passes the guide's 5 deg but not the
fit's leave-one-out check: the fit says so, so the wizard cannot install it."""

from __future__ import annotations

import numpy as np
import pytest

from backend.usecases.calibration_wizard import fit_session, session_segment
from fusion.calibration import Calibration
from fusion.calibration.wizard import CalibrationGuide
from ingest import hardware
from simulator.bench import BenchBoard

RATE_HZ = 20.0


class Bench:
    """A bench board's stream fed to a guide, record by record (its GPS fixes kept)."""

    def __init__(self, serial: int, seed: int):
        self.board = BenchBoard(serial, seed=seed)
        self.stream = self.board.live_records(RATE_HZ)
        self.guide = CalibrationGuide(RATE_HZ)
        self.records: list = []
        self.gps: list = []
        self.tumbles = 0

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds * RATE_HZ))):
            rec, gps, _ = next(self.stream)
            self.records.append(rec)
            if gps is not None:
                self.gps.append(gps)
            si = hardware.sensors_to_si(np.array([rec]))
            self.guide.feed(si["acc_mps2"], si["gyro_rps"], si["mag_ut"])

    def until(self, done, limit_s: float = 60.0) -> None:
        for _ in range(int(limit_s * 4)):
            if done():
                return
            self.run(0.25)
        raise AssertionError(f"the guide never got there: {self.guide.state()['message']}")

    def do_what_is_asked(self, tilt: dict | None = None) -> None:
        tilt = tilt or {}
        while not self.guide.complete:
            step = self.guide.current
            index = self.guide.steps.index(step)
            if step.kind == "face":
                axis, way = step.target.split("_")
                self.board.pose(("+" if way == "up" else "-") + axis, tilt_deg=tilt.get(step.target, 0.0))
            elif step.kind == "turn":
                self.until(lambda: self.guide.state()["turn_phase"] == "ready")
                self.board.turn(step.target, rate_dps=120.0)
            else:  # a tumble, again while the guide asks for more directions (as a person would)
                self.tumbles += 1
                assert self.tumbles <= 3, f"three tumbles and still {self.guide.state()['message']}"
                self.board.tumble(30.0)
                self.until(lambda: not self.board.moving, limit_s=60.0)
                self.run(1.0)
                continue
            self.until(lambda index=index: self.guide.steps[index].done, limit_s=90.0)

    def fit(self):
        segment = session_segment(self.board.board_serial, RATE_HZ, self.records, self.gps)
        return fit_session(segment, Calibration.identity())


@pytest.mark.parametrize(
    "serial, seed",
    [
        (4343, 5),
        (77, 2),
    ],
)
def test_a_guided_session_fits_the_true_j(serial, seed):
    b = Bench(serial, seed)
    b.run(1.0)
    b.do_what_is_asked()
    assert [s.done for s in b.guide.steps] == [True] * 10
    result = b.fit()
    assert result.ok, result.verdict()
    assert sorted(result.session.faces) == sorted(s.target for s in b.guide.steps if s.kind == "face")
    assert len(result.session.rotations) == 3
    true = b.board.true_errors
    assert np.abs(result.calibration.acc.J - true.acc_J).max() < 2e-3
    assert np.abs(result.calibration.acc.E - true.acc_E_mps2).max() < 0.02  # m/s^2: 2 mg


def test_each_mistake_gets_its_message():
    b = Bench(4343, 5)
    b.until(lambda: b.guide.current.target == "z_down")
    assert b.guide.problem == "wrong_face" and "+Z is up" in b.guide.message
    b.board.pose("-z", tilt_deg=12.0)
    b.until(lambda: b.guide.problem == "tilted")
    assert b.guide.message.startswith("tilted 12.")
    b.board.shake(5.0)
    b.until(lambda: b.guide.problem == "moving")
    assert not b.guide.steps[1].done
    for face in ("-z", "+x", "-x", "+y", "-y"):
        step = b.guide.current
        b.board.pose(face)
        b.until(lambda step=step: step.done)
    assert b.guide.current.kind == "turn" and b.guide.current.target == "x"
    b.until(lambda: b.guide.state()["turn_phase"] == "ready")
    b.board.turn("x", rate_dps=120.0, turns=0.5)
    b.until(lambda: b.guide.problem == "not_whole_turn")
    assert "turned 18" in b.guide.message or "turned 17" in b.guide.message
    b.board.turn("z", rate_dps=120.0)
    b.until(lambda: b.guide.problem == "wrong_axis")
    assert b.guide.message.startswith("turned about Z, not X")
    assert b.guide.current.target == "x"


def test_a_face_held_off_level_is_caught_by_the_fit():
    b = Bench(4343, 5)
    b.run(1.0)
    b.do_what_is_asked(tilt={"x_up": 3.0})  # within the guide's 5 deg: ticked off
    result = b.fit()
    assert not result.ok
    assert any(p.kind == "held_wrong" for p in result.errors), result.verdict()
