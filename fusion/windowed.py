"""The batch (smoothed) path over a long sample file in overlapping windows, in flat memory.

`mrec fuse --csv` without `--forward-only` reads the file a chunk at a time (fusion.csv_io) and
fuses each chunk with `fusion.pipeline.fuse(smooth=True)` over a window around it; only the
chunk's own rows are kept. Two parts, two reaches:

- attitude: a fixed-lag smoother (`fusion.estimation.FixedLagSmoother`). Both forward passes go on
  from chunk to chunk with their state carried (they are the whole file's forward passes), the
  RTS smoother runs back over the chunk from `lag_s` after it; each row has seen at least
  `lag_s` of the future (at the end of the file the whole-file run has no more either);
- air data, track and the GPS speed profile: the batch functions over the chunk with
  `context_s` before and after it. They look ahead too (the altitude's sea-level pressure is a
  centred median over 600 s, so 300 s either side gives it whole; the track is interpolated
  between fixes). The track's east and north are from the file's first fix and its distance
  goes on from the previous chunk's;
- the airspeed's zero is the whole file's: it is learned from every still period of the
  recording (their medians interpolated, the calm test against the quietest period, the noise
  floor over all of them), which no window sees. `learn_dp_zero_in_chunks` learns it in a first
  pass over the file (in bounded memory: fusion.dp_zero_pass) and `fuse_in_windows(dp_zero=...)` gives it to every window, so the
  airspeed is the whole file's to rounding.

How far each falls from the whole-file run was measured, not assumed (benchmarks/fixed_lag.py,
docs/benchmarks/fusion.md "Fixed-lag smoothing"); LAG_S is chosen from that table and
TOLERANCE is what it shows there. What cannot be made local is decided from the first window
and kept: the magnetic reference (WMM declination, field strength and dip at the first fix:
the same as the whole file's when its first fix is in the first window), and what the
parameters leave to the data (fusion.pipeline.batch_params: pass 2's motion model, hand-held or
vehicle, and the gyro's noise density at rest), from the first window's chunk and lag_s of
the file after it; the whole-file run decides on the whole file.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator

import numpy as np

from fusion import airdata
from fusion.attitude import FilterParams
from fusion.dp_zero_pass import learn_dp_zero_streamed
from fusion.estimation import AttitudeEstimate, FixedLagSmoother
from fusion.pipeline import _first_fix, batch_params, fuse, magnetic_reference
from fusion.samples import Samples, concat_samples, slice_samples
from fusion.track import track

LAG_S = 240.0  # the future each attitude row is smoothed with (benchmarks/fixed_lag.py: at 120 s the 5 Hz board still moved by 0.03 deg)
# ...on a flight (a file with a pitot): the simulated flights' tilt needs more future than a road's
# or a box's (docs/benchmarks/fusion.md, "The lag for flights": chosen on seed 2's four flights, the
# longest lag measured; there the tilt is within 0.013 deg of the whole file, 0.23 at 240 s)
FLIGHT_LAG_S = 600.0
LEAD_S = 30.0  # the committed past the zero-phase average of the force starts from (10 of its 3 s time constants)
CONTEXT_S = 300.0  # air data and track: half the altitude's 600 s median window, either side
# The largest difference from the whole-file run measured at LAG_S (benchmarks/fixed_lag.py)
# (roll and pitch on boards without a pitot: the simulated flights' tilt needs a longer lag), and the
# airspeed with the whole file's zero from the first pass (tests/fusion/test_windowed.py)
TOLERANCE = {
    "roll_deg": 0.001,
    "pitch_deg": 0.001,
    "heading_deg": 0.001,
    "airspeed_mps": 1e-6,
}  # heading: where the field is trusted


def learn_dp_zero_in_chunks(chunks: Iterable[Samples], **bounds) -> airdata.DpZero | None:
    """The whole file's pitot zero (`airdata.learn_dp_zero`) from a first pass over its chunks, or
    None when there is nothing to learn: no differential or no static pressure (no airspeed), or
    under three rows (the windows are the file).

    In bounded memory (fusion.dp_zero_pass): the still test's whole-file percentiles and medians
    are found exactly by passes over the columns it needs and their moving spreads, spilled to
    temporary files (96 bytes a row on disk), not kept in memory. bounds: its block_rows, cap and bins (tests)."""
    return learn_dp_zero_streamed(chunks, **bounds)


def lag_for(has_pitot: bool) -> float:
    """The smoother's lag for a file: FLIGHT_LAG_S with a pitot (an aircraft), LAG_S without."""
    return FLIGHT_LAG_S if has_pitot else LAG_S


def fuse_in_windows(
    chunks: Iterable[Samples],
    *,
    lag_s: float = LAG_S,
    lead_s: float = LEAD_S,
    context_s: float = CONTEXT_S,
    params: FilterParams | None = None,
    dp_zero: airdata.DpZero | None = None,
    decided: Callable[[FilterParams], None] | None = None,
) -> Iterator[dict[str, np.ndarray]]:
    """The smoothed result of each chunk of `chunks` (in time order), one dict per chunk, in order.

    dp_zero: the whole file's pitot zero (`learn_dp_zero_in_chunks`); without it each window
    learns its own from the still periods it sees. A chunk is fused once max(lag_s, context_s) of samples after it have been read (or the input
    ended): the chunk, that much before and after it are held, not the file. decided: called once
    with the parameters the first window decided (`fusion.pipeline.batch_params`), for reports."""
    windows = _Windows(lag_s, context_s, lead_s, params, dp_zero, decided)
    ahead_s = max(lag_s, context_s)
    pending: deque[Samples] = deque()
    for chunk in chunks:
        if len(chunk) == 0:
            continue
        pending.append(chunk)
        while len(pending) > 1 and pending[-1].t_s[-1] - pending[0].t_s[-1] >= ahead_s:
            yield windows.fuse_first(pending)
    while pending:
        yield windows.fuse_first(pending)


class _Windows:
    """What goes from one window to the next: the context before, the magnetic reference, the
    track's origin and distance, the smoother."""

    def __init__(
        self,
        lag_s: float,
        context_s: float,
        lead_s: float,
        params: FilterParams | None,
        dp_zero: airdata.DpZero | None,
        decided: Callable[[FilterParams], None] | None = None,
    ):
        self.lag_s, self.context_s, self.lead_s, self.params = lag_s, context_s, lead_s, params
        self.decided = decided
        self.smoother: FixedLagSmoother | None = None  # made on the first window, with its motion model
        self.dp_zero = dp_zero
        self.before: Samples | None = None
        self.mref: np.ndarray | None = None
        self.origin: tuple[float, float, float] | None = None
        self.distance_m = np.nan  # the last committed row's distance

    def fuse_first(self, pending: deque) -> dict[str, np.ndarray]:
        """Fuse pending[0] in its window and drop it from `pending`: its rows of the result."""
        chunk = pending.popleft()
        t_end = chunk.t_s[-1]
        after = []
        for later in pending:
            k = int(np.searchsorted(later.t_s, t_end + max(self.lag_s, self.context_s), side="right"))
            after.append(slice_samples(later, 0, k))
            if k < len(later):
                break
        before = [] if self.before is None else [self.before]
        window = concat_samples([*before, chunk, *after])
        first_fix = _first_fix(window)
        if self.mref is None and (first_fix is not None or self.before is None):
            has_mag = window.mag_ut is not None and bool(np.isfinite(window.mag_ut).all(axis=1).any())
            self.mref = magnetic_reference(window)[0] if has_mag else None
        if self.smoother is None:
            # what the parameters leave to the data (pass 2's motion model, the gyro's noise at rest),
            # decided on the first window and kept
            self.params = batch_params(window, self.params)
            self.smoother = FixedLagSmoother(self.params, self.lead_s)
            if self.decided is not None:
                self.decided(self.params)
        if self.origin is None and first_fix is not None:
            self.origin = track(window.t_s, window.lat_deg, window.lon_deg, window.alt_m).origin
        a, b = (0 if self.before is None else len(self.before)), len(chunk)
        c = int(np.searchsorted(window.t_s, t_end + self.lag_s, side="right"))  # the smoother's last row + 1

        def attitude(t_s, gyro, acc, mag, gps, mref, params, smooth, ground, course=None) -> AttitudeEstimate:
            """The fixed-lag smoother over the chunk and its lag (the other rows NaN)."""

            def rows(x):
                return None if x is None else x[a:c]

            ref = rows(mref) if mref is not None and np.ndim(mref) > 1 else mref
            est = self.smoother.window(
                rows(t_s), rows(gyro), rows(acc), rows(mag), rows(gps), ref, rows(ground), rows(course), n_own=b
            )
            return _pad(est, a, len(t_s) - c)

        out = fuse(
            window,
            smooth=True,
            params=self.params,
            mag_reference=self.mref,
            attitude=attitude,
            track_origin=self.origin,
            dp_zero=self.dp_zero,
        )
        result = {name: column[a : a + b] for name, column in out.items()}
        if a and np.isfinite(self.distance_m) and np.isfinite(out["distance_m"][a - 1]):
            result["distance_m"] = result["distance_m"] + (self.distance_m - out["distance_m"][a - 1])
        self.distance_m = float(result["distance_m"][-1])
        kept = concat_samples([*before, chunk])
        k = int(np.searchsorted(kept.t_s, t_end - self.context_s, side="left"))
        self.before = slice_samples(kept, k, len(kept))
        return result


def _pad(est: AttitudeEstimate, n_before: int, n_after: int) -> AttitudeEstimate:
    """est with rows of NaN before and after it (the window's context beyond the smoother's rows)."""

    def pad(x: np.ndarray, fill) -> np.ndarray:
        return np.concatenate(
            [np.full((n_before, *x.shape[1:]), fill, dtype=x.dtype), x, np.full((n_after, *x.shape[1:]), fill, x.dtype)]
        )

    return AttitudeEstimate(
        r=pad(est.r, np.nan),
        gyro_drift_rps=pad(est.gyro_drift_rps, np.nan),
        psi_rad=pad(est.psi_rad, np.nan),
        p_rr=pad(est.p_rr, np.nan),
        heading_var_rad2=pad(est.heading_var_rad2, np.nan),
        flags=pad(est.flags, 0),
        smoothed=True,
    )
