"""The simulated board as a device: identity, the scenario recorded on its flash chip,
and an endless live stream of records for the serial port (simulator/pty_board.py, whose
firmware, simulator/firmware.py, serves them).

Live motion is generated a minute at a time (bench handling, or a car lapping a
figure-eight), each minute starting and ending at rest, through the same truth, error
model and GPS as `simulate()`; the sensor error state (bias random walks, GPS error)
carries over from minute to minute. Nothing here paces time: the caller does.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from ingest import record_counter
from ingest.flash.format import N_PAGES, PAGE_SIZE
from ingest.records import RecordFlag
from simulator.gps import GpsErrorModel, fix_times_s, nmea_sentences, simulate_fixes
from simulator.mems import BoardErrors, SensorModel
from simulator.motion import CAR, MotionBuilder
from simulator.scenarios import SCENARIOS, TAIYUAN, VARIANTS, _utc_ms
from simulator.simulation import DEFAULT_BOARD_SERIAL, format_version, oversampling, run_records, simulate
from simulator.truth import PhysicalTruth

FIRMWARE = "mrec-sim 1.0 (3x ADIS16100, 2x ADIS16209, HMC5843, MPXA4115, SM5651, AT45DB321)"
SCENARIO_ALIASES = {
    "transport": "storage-box",
    "cube": "calibration-cube",
    "car": "car-figure8",
    "figure8": "car-figure8",
}
LIVE_MOTIONS = ("bench", "drive")
LIVE_CHUNK_S = 60.0


def _scenario_name(name: str) -> str:
    name = SCENARIO_ALIASES.get(name, name)
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; choose one of: {', '.join(SCENARIOS)}")
    return name


class SimulatedBoard:
    """SimulatedBoard(board_serial, *, seed=0, scenario="storage-box"); the first argument may
    also be the scenario name (SimulatedBoard("car-figure8", seed=3, board_serial=7))."""

    def __init__(
        self,
        serial_or_scenario: int | str | None = None,
        /,
        *,
        seed: int = 0,
        scenario: str | None = None,
        board_serial: int | None = None,
        duration_scale: float = 1.0,
        live_motion: str = "bench",
    ):
        if isinstance(serial_or_scenario, str):
            scenario = scenario or serial_or_scenario
        elif serial_or_scenario is not None:
            board_serial = serial_or_scenario
        if board_serial is None:
            board_serial = DEFAULT_BOARD_SERIAL
        if live_motion not in LIVE_MOTIONS:
            raise ValueError(f"live_motion must be one of {LIVE_MOTIONS}")
        self.board_serial = int(board_serial)
        self.seed = int(seed)
        self.scenario = _scenario_name(scenario or "storage-box")
        self.duration_scale = float(duration_scale)
        self.live_motion = live_motion
        self.firmware = FIRMWARE
        self.format_version = format_version()
        self.variant = VARIANTS.get(self.scenario, "standard")
        self._image: bytes | None = None
        self._result = None

    @property
    def identity(self) -> dict:
        return {
            "board_serial": self.board_serial,
            "format_version": self.format_version,
            "firmware": self.firmware,
            "model": "MREC-SIM-HG" if self.variant == "high-g" else "MREC-SIM",
            "page_size": PAGE_SIZE,
            "page_count": N_PAGES,
            "variant": self.variant,
            "accelerometers": "ADIS16209 x2 + ADXL375" if self.variant == "high-g" else "ADIS16209 x2",
        }

    def simulation(self):
        """The SimulationResult behind the flash image (computed once)."""
        if self._result is None:
            self._result = simulate(
                self.scenario, seed=self.seed, board_serial=self.board_serial, duration_scale=self.duration_scale
            )
        return self._result

    def flash_image(self) -> bytes:
        if self._image is None:
            self._image = self.simulation().image()
        return self._image

    @staticmethod
    def nmea_for(gps) -> list[str]:
        """GGA and RMC sentences of a GPS record (what the module sent for that fix)."""
        return nmea_sentences(gps)

    def live_records(self, rate_hz: float, *, start_tick: int = 0) -> Iterator[tuple]:
        """Endless (sensor record, GPS record or None, NMEA sentences) for the live stream.

        sensor: a SENSOR_DTYPE np.void with the LIVE flag; ticks increase by one from
        start_tick. gps: the fix decoded at this record (about once a second), else None;
        its sentences are the GGA and RMC the module sent, [] between fixes.
        """
        rate = float(rate_hz)
        if not (1.0 <= rate <= 100.0):
            raise ValueError(f"live rate must be within 1..100 Hz, got {rate_hz}")
        board = BoardErrors.for_board(self.board_serial, self.seed + 1000)
        rng = np.random.default_rng([self.seed & 0xFFFFFFFF, self.board_serial & 0xFFFFFFFF, 77])
        motion_rng = np.random.default_rng([self.seed & 0xFFFFFFFF, 78])
        gps_rng = np.random.default_rng([self.seed & 0xFFFFFFFF, 79])
        sensors = SensorModel(board, rng, rate * oversampling(rate))
        gps_state: dict = {}
        model = GpsErrorModel()
        base_utc = _utc_ms(2026, 12, 13, 1, 0, 0, 250)
        n_chunk = int(round(LIVE_CHUNK_S * rate))
        chunk_s = n_chunk / rate
        heading = 20.0
        tick = int(start_tick)
        chunk = 0
        while True:
            t0 = chunk * chunk_s
            mb = MotionBuilder(*TAIYUAN, base_utc + int(round(t0 * 1000)), motion_rng, heading_deg=heading, temp_c=23.0)
            if self.live_motion == "drive":
                _drive_minute(mb, chunk_s)
            else:
                _bench_minute(mb, chunk_s)
            traj = mb.build()
            heading = float(np.rad2deg(traj.att_knots[-1, 0]))
            physical = PhysicalTruth(traj)
            records, _, _ = run_records(physical, sensors, rate, 1, n_chunk, keep_truth=False)
            t_fix = fix_times_s(traj.start_utc_ms, chunk_s)
            t_fix = t_fix[t_fix > 0.0]
            fixes = simulate_fixes(physical.at(t_fix), traj.start_utc_ms, rate, gps_rng, model, state=gps_state)
            at_row = {}
            for g in fixes:
                row = min(max(int(g["tick"]) - 1, 0), n_chunk - 1)
                at_row.setdefault(row, g)
            for i in range(n_chunk):
                yield live_row(records[i], tick, at_row.get(i))
                tick += 1
            chunk += 1


def _bench_minute(mb: MotionBuilder, duration_s: float) -> None:
    """A person handling the board on a bench: tilts, turns, a lift, a full turn; ends level at rest."""
    rng = mb.rng
    mb.still(rng.uniform(4.0, 10.0))
    while mb.now < duration_s - 20.0:
        kind = rng.choice(["tilt", "turn", "lift", "roll", "still"])
        if kind == "tilt":
            mb.move(1.5, d_att_deg=(0.0, rng.uniform(-40, 40), rng.uniform(-30, 30)))
            mb.still(rng.uniform(1.0, 4.0))
            mb.move(1.5, att_deg=(np.rad2deg(mb.attitude[0]), 0.0, 0.0))
        elif kind == "turn":
            mb.move(rng.uniform(2.0, 4.0), d_att_deg=(rng.uniform(-180, 180), 0.0, 0.0))
        elif kind == "lift":
            mb.move(1.2, d_pos=(0.0, 0.0, 0.25))
            mb.move(
                2.0,
                d_pos=(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), 0.0),
                d_att_deg=(rng.uniform(-30, 30), 5, -4),
            )
            mb.move(1.2, d_pos=(0.0, 0.0, -0.25), att_deg=(np.rad2deg(mb.attitude[0]), 0.0, 0.0))
        elif kind == "roll":
            mb.move(4.0, d_att_deg=(0.0, 0.0, 360.0 * rng.choice([-1, 1])))
        mb.still(rng.uniform(1.0, 5.0))
    mb.move(2.0, d_pos=-mb.position * np.array([1.0, 1.0, 1.0]), att_deg=(np.rad2deg(mb.attitude[0]), 0.0, 0.0))
    mb.still(max(duration_s - mb.now + 1.0, 1.0))


def _drive_minute(mb: MotionBuilder, duration_s: float) -> None:
    """One figure-eight lap of a car from rest to rest."""
    v = float(mb.rng.uniform(9.0, 12.0))
    rate = float(np.rad2deg(v / 25.0))
    t360 = 360.0 / rate
    mb.still(2.0)
    mb.drive([(5.0, v, 0.0), (t360, v, -rate), (t360, v, rate), (3.0, v, 0.0)], CAR)
    mb.still(max(duration_s - mb.now + 1.0, 1.0))


def live_row(record, tick: int, fix) -> tuple:
    """One streamed record stamped with its tick and the LIVE flag, and the GPS fix that shares
    its tick with the fix's NMEA sentences (None and [] where no fix falls on it)."""
    rec = record.copy()
    rec["tick"] = record_counter.wrap(tick)
    rec["flags"] = int(rec["flags"]) | int(RecordFlag.LIVE)
    if fix is None:
        return rec, None, []
    g = fix.copy()
    g["tick"] = rec["tick"]
    return rec, g, nmea_sentences(g)
