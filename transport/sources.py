"""The detectors' input from what mrec already has: a parsed dump with its fused segments, or
the samples of a CSV from any logger with their fused result.

Fusing is the caller's (fusion.pipeline.fuse_segment for a dump, fusion.pipeline.fuse for
samples): this module only joins fusion's columns with what the raw records add (ticks,
flags, the trigger, whether the segment was closed).
"""

from __future__ import annotations

import numpy as np

from fusion.samples import Samples
from ingest.bursts import Burst
from ingest.records import Segment
from transport.detect import HIGH_RATE_HZ
from transport.model import G0_MPS2, AccelWindow, TripSegment
from transport.shocks import clipped
from transport.signals import runs

MIN_WINDOW_SAMPLES = 8  # a piece of a damaged burst shorter than this is not analysed


def windows_from_burst(burst: Burst, start_tick: int, record_rate_hz: float) -> list[AccelWindow]:
    """A decoded event burst as high-rate windows on its segment's clock (the records' `t_s`).

    The accelerometer's X, Y, Z in nominal m/s^2 (the redundant X2 channel is not part of |a|),
    railed samples marked saturated with the part's range. Samples whose flash slots were lost
    are not invented: a damaged burst becomes one window per run of surviving samples.
    """
    t = burst.trigger_s(start_tick, record_rate_hz) + burst.t_ms() / 1000.0
    acc = burst.acc_mps2()[:, :3]
    sat = burst.acc_saturated()[:, :3]
    out = []
    for a, b in runs(np.asarray(burst.acc_valid, bool)):
        if b - a < MIN_WINDOW_SAMPLES:
            continue
        out.append(
            AccelWindow(
                t_s=t[a:b],
                acc_mps2=acc[a:b],
                rate_hz=float(burst.rate_hz),
                saturated=sat[a:b],
                acc_range_mps2=float(burst.range_g) * G0_MPS2,
                source="burst",
                trigger=burst.reason.name.lower(),
                segment=int(burst.segment_index),
                part=burst.part.name.lower(),
            )
        )
    return out


def segment_from_records(segment: Segment, fused: dict[str, np.ndarray]) -> TripSegment:
    """One dump segment (raw) and its fused columns, with its event bursts (format 2)."""
    windows = [w for b in segment.bursts for w in windows_from_burst(b, segment.start_tick, segment.rate_hz)]
    fixes = segment.gps[(segment.gps["fix"] > 0) & (segment.gps["utc_ms"] > 0)] if len(segment.gps) else segment.gps
    return TripSegment(
        index=int(segment.segment_index),
        columns=fused,
        rate_hz=float(segment.rate_hz),
        trigger=segment.trigger.name.lower(),
        start_tick=int(segment.start_tick),
        flags=np.asarray(segment.sensors["flags"]).astype(np.uint16),
        bursts=windows,
        closed=bool(segment.closed),
        head_lost=bool(segment.head_lost),
        board_serial=int(segment.board_serial),
        gps_tick=np.asarray(fixes["tick"], np.int64),
        gps_utc_ms=np.asarray(fixes["utc_ms"], np.float64),
    )


def segments_from_dump(segments: list[Segment], fused: list[dict[str, np.ndarray]]) -> list[TripSegment]:
    if len(segments) != len(fused):
        raise ValueError(f"{len(segments)} segments but {len(fused)} fused results")
    return [segment_from_records(s, f) for s, f in zip(segments, fused) if s.n_records > 0]


def segment_from_samples(
    samples: Samples, fused: dict[str, np.ndarray], *, acc_range_g: float | None = None, index: int = 0
) -> TripSegment:
    """A CSV's samples as one segment; at HIGH_RATE_HZ or more also one high-rate window.

    The accelerometer's range: `acc_range_g` when the logger's is known; else clipping is
    recognised in the data (an axis held at its extreme for consecutive samples).
    """
    rate = samples.rate_hz
    seg = TripSegment(index=index, columns=fused, rate_hz=float(rate), trigger="manual")
    if rate >= HIGH_RATE_HZ:
        acc = np.asarray(samples.acc_mps2, float)
        if acc_range_g is not None:
            limit = acc_range_g * G0_MPS2
            sat = np.abs(acc) >= limit * (1.0 - 1e-6)
            seen: float | None = limit
        else:
            sat, seen = clipped(acc)
        t = np.asarray(samples.t_s, float)
        seg.bursts.append(
            AccelWindow(
                t_s=t,
                acc_mps2=acc,
                rate_hz=float(rate),
                gyro_rps=samples.gyro_rps,
                saturated=sat,
                acc_range_mps2=seen,
                source="csv",
                segment=index,
            )
        )
    return seg
