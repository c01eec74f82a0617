"""A fusion worker's work: claim a job, fuse its dump with the board's current calibration,
write the results in one unit of work; or record why it failed.

The raw file is decoded here (fusion needs the records, which the store does not keep);
the damage report and the boards come from what accepting the dump stored, so a dump is
parsed for its report and its boards resolved once, at intake.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np

from backend.permissions import Actor, Resource
from backend.store import LeaseLost, SegmentResult  # noqa: F401  (LeaseLost: what fuse_job raises)
from backend.usecases import trips
from backend.usecases.context import App
from ingest import record_counter

REPORT_EVERY_S = 0.2
log = logging.getLogger(__name__)


def claim_job(app: App, actor: Actor, owner: str) -> dict | None:
    """The oldest claimable job, leased to `owner`; None when the queue is empty."""
    app.permissions.require(actor, "job.process", Resource("job"))
    return app.store.jobs.claim(owner, app.settings.lease_s, app.settings.max_attempts)


def renew_lease(app: App, actor: Actor, job_id: int, owner: str) -> bool:
    """Keep the job during a long stage; False once another worker has it."""
    app.permissions.require(actor, "job.process", Resource("job", job_id))
    return app.store.jobs.renew(job_id, owner, app.settings.lease_s)


def fail_job(app: App, actor: Actor, job_id: int, owner: str, message: str) -> bool:
    app.permissions.require(actor, "job.process", Resource("job", job_id))
    return app.store.jobs.mark_failed(job_id, owner, message)


def release_job(app: App, actor: Actor, job_id: int, owner: str) -> bool:
    """Back to the queue, the attempt not counted: the worker could not finish for a reason
    that is not the dump's (the disk is full). It is taken again once there is room."""
    app.permissions.require(actor, "job.process", Resource("job", job_id))
    return app.store.jobs.release(job_id, owner)


def worker_state(app: App, actor: Actor, worker: str, state: str | None = None, note: str | None = None) -> None:
    """The worker process is alive (every few seconds); with `state`, now starting (importing and
    compiling fusion), ready (claiming jobs) or waiting (for disk space, or after an error: `note`)."""
    import os
    import socket

    app.permissions.require(actor, "job.process", Resource("worker", worker))
    app.store.workers.beat(worker, socket.gethostname(), os.getpid(), state, note)


def retire_worker(app: App, actor: Actor, worker: str) -> None:
    app.permissions.require(actor, "job.process", Resource("worker", worker))
    app.store.workers.remove(worker)


def warm_up() -> float:
    """Import and compile what fusing a dump needs (numba's filter, the smoother, air data, the
    track, the flash parser, event detection's Viterbi) on a few synthetic samples, and load the gazetteer the trip's place
    names come from (transport.places), so that the first real job does not pay for it; seconds
    taken. A worker says it is ready only after this."""
    import numpy as np

    from fusion.pipeline import fuse
    from fusion.samples import Samples
    from ingest.flash import parse_image  # noqa: F401  (imported for the first job)
    from transport.places import nearest_place
    from transport.viterbi import viterbi

    t0 = time.monotonic()
    n = 50
    t = np.arange(n) / 5.0
    fix = np.where(np.arange(n) % 5 == 0, 1.0, np.nan)
    samples = Samples(
        t_s=t,
        gyro_rps=np.zeros((n, 3)),
        acc_mps2=np.tile([0.0, 0.0, 9.80665], (n, 1)),
        mag_ut=np.tile([30.0, 0.0, -40.0], (n, 1)),
        pressure_pa=np.full(n, 100_000.0),
        diff_pressure_pa=np.zeros(n),
        temp_c=np.full(n, 20.0),
        lat_deg=30.5 * fix,
        lon_deg=114.3 * fix,
        alt_m=100.0 * fix,
        gps_speed_mps=0.0 * fix,
        gps_course_deg=0.0 * fix,
    )
    fuse(samples)
    fuse(samples, smooth=False)  # a CSV's forward path: the gyro's noise learnt at rest (fusion.stillness.RestNoise)
    viterbi(np.zeros((2, 2)), 1.0)  # event detection's motion states (transport.motion), after every fuse
    warm_live()
    nearest_place(30.5, 114.3)  # the gazetteer's table loads once per process (seconds)
    return time.monotonic() - t0


def warm_live() -> None:
    """The live path's compiled conversion and forward filter (fusion.live_kernel, numba's cache
    on disk): compiled here once, no live stream waits for the compiler. `mrec serve` runs it in
    the background at its start (`warm_live_in_background`): the API process loads the cache
    before the first board streams, not when it does."""
    import numpy as np

    from fusion.stream import LiveFuser
    from ingest.records import SENSOR_DTYPE

    LiveFuser(board_serial=0, rate_hz=100.0).push_many(np.array([0.0, 0.01]), np.zeros(2, SENSOR_DTYPE), [None, None])


def warm_live_in_background() -> threading.Thread:
    """warm_live in a daemon thread (a stream that starts meanwhile waits only for the rest of
    it, on numba's compile lock); the thread, started."""

    def run() -> None:
        t0 = time.monotonic()
        try:
            warm_live()
        except Exception:  # a failed warm-up only costs the first stream its wait
            log.exception("live path warm-up failed")
            return
        log.info("live path warmed up in %.1f s", time.monotonic() - t0)

    thread = threading.Thread(target=run, name="mrec-warm-live", daemon=True)
    thread.start()
    return thread


class _Progress:
    """Throttled stage/percent reports; each one also renews the lease."""

    def __init__(self, app: App, job_id: int, owner: str):
        self.app, self.job_id, self.owner = app, job_id, owner
        self._last = 0.0

    def __call__(self, stage: str, percent: float, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self._last >= REPORT_EVERY_S:
            self._last = now
            self.app.store.jobs.report(self.job_id, self.owner, stage, percent, self.app.settings.lease_s)


def _segment_damage(segment, report: dict) -> dict:
    """The parts of the dump's damage report that fall inside this segment's ticks, and
    whether the segment was cut before its end or lost its first page."""
    ticks = segment.sensors["tick"]
    edges = {"cut": not segment.closed, "head_lost": bool(segment.head_lost)}
    if ticks.shape[0] == 0:
        return {"gaps": [], "missing_records": 0, **edges}
    lo = int(ticks[0])
    span = record_counter.offset(int(ticks[-1]), lo)  # the segment's ticks may run through 2**32
    gaps = [
        g
        for g in report.get("gaps", [])
        if g.get("after_tick") is not None and record_counter.offset(int(g["after_tick"]), lo) <= span
    ]
    return {"gaps": gaps, "missing_records": sum(int(g.get("missing_records", 0)) for g in gaps), **edges}


def _segment_progress(progress: _Progress, done: int, n: int, total: int) -> Callable:
    """fusion's progress callback for one segment, as the job's percent (5-90 %)."""

    def on_progress(*args, **kwargs):
        nums = [a for a in (*args, *kwargs.values()) if isinstance(a, (int, float)) and not isinstance(a, bool)]
        frac = float(nums[-1]) if nums else 0.0
        frac = frac / 100.0 if frac > 1.0 else frac
        progress("fuse", 5 + 85 * (done + max(0.0, min(1.0, frac)) * n) / total)

    return on_progress


def _record_flags(segment, columns: dict) -> np.ndarray:
    """The records' firmware flags beside their fused rows (stored for dumps and live sessions
    alike, backend/store/samples.RECORD_COLUMNS); NaN if fusion did not keep one row per record."""
    flags = np.asarray(segment.sensors["flags"], dtype=np.float64)
    return flags if flags.shape == np.shape(columns["t_s"]) else np.full(np.shape(columns["t_s"]), np.nan)


def _detect_events(segments, fused_columns: list[dict]) -> trips.Detected:
    """The trip and its events from the segments just fused (transport.detect), in the
    segments' order; their recording ids are filled in once the results are stored."""
    from transport.sources import segments_from_dump

    inputs = [
        trips.SegmentInput(int(s.segment_index), int(len(c["t_s"])), float(c["t_s"][0]) if len(c["t_s"]) else 0.0)
        for s, c in zip(segments, fused_columns)
    ]
    try:
        trip_segments = segments_from_dump(segments, fused_columns)
    except ValueError as exc:
        return trips.Detected(None, inputs, error=f"event detection failed: {exc}")
    return trips.detect_trip(trip_segments, inputs)


def fuse_job(app: App, actor: Actor, job: dict, owner: str) -> dict:
    """Fuse the job's dump, then replace its results in one transaction; the job's result.
    Raises LeaseLost when another worker took the job meanwhile (nothing is written)."""
    from fusion.calibration import Calibration
    from fusion.pipeline import fuse_segment
    from ingest.flash import parse_image

    app.permissions.require(actor, "job.process", Resource("dump", job["dump_id"]))
    store = app.store
    progress = _Progress(app, job["id"], owner)
    progress("parse", 1, force=True)
    dump = store.dumps.get(job["dump_id"])
    parsed = parse_image(store.dumps.raw_path(dump).read_bytes())  # the records; the report is intake's
    report = dump["parse_report"]
    board_id = dump["board_id"]
    if board_id is None:
        raise ValueError("the dump names no board serial; its recordings cannot be filed")
    cal_row = store.boards.current_calibration(board_id)
    calibration = Calibration.from_json(cal_row["calibration"]) if cal_row else None
    segment_boards = store.boards.ids_by_serial(int(s.board_serial) for s in parsed.segments)

    segments = [s for s in parsed.segments if s.n_records > 0]
    total = sum(s.n_records for s in segments) or 1
    fused_columns: list[dict] = []
    done = 0
    results: list[SegmentResult] = []
    progress("fuse", 5, force=True)
    for seg in segments:
        columns = fuse_segment(
            seg, calibration=calibration, progress=_segment_progress(progress, done, seg.n_records, total)
        )
        done += seg.n_records
        fused_columns.append(columns)
        progress("fuse", 5 + 85 * done / total)
        results.append(
            SegmentResult(
                segment_index=int(seg.segment_index),
                trigger=getattr(seg.trigger, "name", str(seg.trigger)),
                start_tick=int(seg.start_tick),
                rate_hz=float(seg.rate_hz),
                columns={**columns, "record_flags": _record_flags(seg, columns)},
                start_utc_ms=int(seg.start_utc_ms) or None,
                damage=_segment_damage(seg, report),
                board_id=segment_boards.get(int(seg.board_serial)),
            )
        )

    progress("events", 90, force=True)
    detected = _detect_events(segments, fused_columns)
    progress("store", 92, force=True)
    with store.transaction():
        store.jobs.fence(job["id"], owner)
        ids = store.recordings.replace_dump_results(dump["id"], board_id, cal_row["id"] if cal_row else None, results)
        for seg_input, rec_id in zip(detected.inputs, ids):
            seg_input.recording_id = rec_id
        trips.store_dump_trip(app, actor, dump, detected, cal_row["id"] if cal_row else None)
        result = {
            "recording_ids": ids,
            "n_samples": done,
            "n_segments": len(results),
            "calibration_version": cal_row["version"] if cal_row else None,
            "n_events": len(detected.report.events()) if detected.report is not None else 0,
            "events_error": detected.error,
        }
        store.jobs.mark_done(job["id"], result)
        store.dumps.set_status(dump["id"], "ready")
    return result
