"""`mrec fuse --csv`: samples from any hardware in SI units, and the fused result as CSV.

Input columns (header row, any order, extra columns ignored; docs/fusion.md):
required t_s, gyro_x_rps, gyro_y_rps, gyro_z_rps, acc_x_mps2, acc_y_mps2, acc_z_mps2;
optional mag_x_ut, mag_y_ut, mag_z_ut, pressure_pa, diff_pressure_pa, temp_c, lat_deg, lon_deg,
alt_m, gps_speed_mps, gps_course_deg, each empty where absent (GPS between fixes). Values
outside PHYSICAL_RANGES (a unit or export error, such as 1e308) are refused with their line.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from fusion.samples import Samples, concat_samples

REQUIRED = ("t_s", "gyro_x_rps", "gyro_y_rps", "gyro_z_rps", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2")
OPTIONAL = (
    "mag_x_ut",
    "mag_y_ut",
    "mag_z_ut",
    "pressure_pa",
    "diff_pressure_pa",
    "temp_c",
    "lat_deg",
    "lon_deg",
    "alt_m",
    "gps_speed_mps",
    "gps_course_deg",
)
OUTPUT_ALWAYS = ("t_s", "roll_deg", "pitch_deg", "heading_deg", "roll_std_deg", "pitch_std_deg", "heading_std_deg")
OUTPUT_WHERE_AVAILABLE = ("alt_m", "airspeed_mps", "east_m", "north_m", "up_m", "speed_mps", "course_deg", "distance_m")


class CsvInputError(ValueError):
    """The CSV cannot be read as samples; the message names the line and column."""


def _axes(prefix: str, unit: str, bound: float) -> dict[str, tuple[float, float]]:
    return {f"{prefix}_{axis}_{unit}": (-bound, bound) for axis in "xyz"}


# What a sensor on a vehicle can report, generously: outside these a value is a unit or export
# error (a 1e308 gyro rate fused to an empty attitude, a 1e308 speed was written out as such).
PHYSICAL_RANGES: dict[str, tuple[float, float]] = {
    "t_s": (-1e10, 1e10),  # seconds: three centuries either way
    **_axes("gyro", "rps", 50.0),  # 2865 deg/s, beyond any MEMS gyro
    **_axes("acc", "mps2", 2000.0),  # 200 g
    **_axes("mag", "ut", 10_000.0),  # 10 mT; the Earth's field is 25-65 uT
    "pressure_pa": (1.0, 200_000.0),  # vacuum to twice sea level
    "diff_pressure_pa": (-100_000.0, 100_000.0),
    "temp_c": (-100.0, 200.0),
    "lat_deg": (-90.0, 90.0),
    "lon_deg": (-180.0, 360.0),
    "alt_m": (-1_000.0, 100_000.0),
    "gps_speed_mps": (0.0, 2_000.0),
    "gps_course_deg": (-360.0, 720.0),
}

CHUNK_ROWS = 65_536


def read_samples_csv(source: str | Path | io.TextIOBase) -> Samples:
    """The whole file as one Samples (the chunks of `iter_sample_chunks` joined)."""
    return concat_samples(list(iter_sample_chunks(source)))


def iter_sample_chunks(source: str | Path | io.TextIOBase, rows: int = CHUNK_ROWS) -> Iterator[Samples]:
    """The CSV as Samples of at most `rows` rows each, in order: parsed into numpy arrays a chunk
    at a time (a million rows as Python floats took over a gigabyte), each value checked against
    PHYSICAL_RANGES and t_s checked to increase across chunks; errors name the line and column."""
    if isinstance(source, (str, Path)):
        try:
            handle = open(source, newline="", encoding="utf-8-sig")
        except OSError as e:
            raise CsvInputError(f"cannot open {source}: {e.strerror or e}") from e
        with handle:
            yield from _chunks(handle, rows)
    else:
        yield from _chunks(source, rows)


def _chunks(handle: Iterable[str], rows: int) -> Iterator[Samples]:
    try:
        reader = csv.reader(handle)
        header = next(reader, None)
    except (csv.Error, UnicodeDecodeError) as e:
        raise CsvInputError(f"not a CSV text file: {e}") from e
    if header is None:
        raise CsvInputError("the file is empty: expected a header row with " + ", ".join(REQUIRED))
    names = [h.strip() for h in header]
    missing = [c for c in REQUIRED if c not in names]
    if missing:
        raise CsvInputError("missing required column(s): " + ", ".join(missing))
    wanted = [c for c in REQUIRED + OPTIONAL if c in names]
    index = [names.index(c) for c in wanted]
    required = [c in REQUIRED for c in wanted]
    bounds = [PHYSICAL_RANGES[c] for c in wanted]
    buf = np.empty((rows, len(wanted)))
    lines = np.empty(rows, dtype=np.int64)
    n, t_last, line_last, any_rows = 0, None, 0, False
    try:
        for line_no, row in enumerate(reader, start=2):
            if not row or all(not cell.strip() for cell in row):
                continue
            out = buf[n]
            for j, (c, i, req, (lo, hi)) in enumerate(zip(wanted, index, required, bounds)):
                cell = row[i].strip() if i < len(row) else ""
                if cell == "":
                    if req:
                        raise CsvInputError(f"line {line_no}: required column {c} is empty")
                    out[j] = math.nan
                    continue
                try:
                    v = float(cell)
                except ValueError:
                    raise CsvInputError(f"line {line_no}: column {c}: {cell!r} is not a number") from None
                if math.isnan(v):
                    if req:
                        raise CsvInputError(f"line {line_no}: required column {c} is {cell!r}")
                elif not lo <= v <= hi:
                    raise CsvInputError(
                        f"line {line_no}: column {c}: {cell} is outside what a sensor reports "
                        f"({lo:g} to {hi:g}); check the units (docs/fusion.md)"
                    )
                out[j] = v
            lines[n] = line_no
            n += 1
            if n == rows:
                t_last, line_last = _check_time(buf[:n, 0], lines[:n], t_last, line_last)
                yield _samples(wanted, buf[:n].copy())
                any_rows, n = True, 0
    except (csv.Error, UnicodeDecodeError) as e:
        raise CsvInputError(f"not a CSV text file: {e}") from e
    if n == 0 and not any_rows:
        raise CsvInputError("no data rows after the header")
    if n:
        _check_time(buf[:n, 0], lines[:n], t_last, line_last)
        yield _samples(wanted, buf[:n].copy())


def _check_time(t: np.ndarray, lines: np.ndarray, t_prev: float | None, line_prev: int) -> tuple[float, int]:
    """t_s must increase, also from one chunk to the next; (the chunk's last t_s and line)."""
    full = t if t_prev is None else np.concatenate([[t_prev], t])
    at = np.concatenate([[line_prev], lines]) if t_prev is not None else lines
    bad = np.flatnonzero(~(np.diff(full) > 0))
    if bad.size:
        k = int(bad[0])
        raise CsvInputError(f"line {at[k + 1]}: t_s {full[k + 1]} is not after {full[k]} (t_s must increase)")
    return float(t[-1]), int(lines[-1])


def _samples(wanted: list[str], block: np.ndarray) -> Samples:
    a = {c: block[:, j] for j, c in enumerate(wanted)}

    def vec(prefix: str, unit: str):
        cols = [f"{prefix}_{axis}_{unit}" for axis in "xyz"]
        if not all(c in a for c in cols):
            return None
        return np.stack([a[c] for c in cols], axis=1)

    return Samples(
        t_s=a["t_s"],
        gyro_rps=vec("gyro", "rps"),
        acc_mps2=vec("acc", "mps2"),
        mag_ut=vec("mag", "ut"),
        pressure_pa=a.get("pressure_pa"),
        diff_pressure_pa=a.get("diff_pressure_pa"),
        temp_c=a.get("temp_c"),
        lat_deg=a.get("lat_deg"),
        lon_deg=a.get("lon_deg"),
        alt_m=a.get("alt_m"),
        gps_speed_mps=a.get("gps_speed_mps"),
        gps_course_deg=a.get("gps_course_deg"),
    )


def output_columns(result: dict[str, np.ndarray]) -> list[str]:
    """The always-present attitude columns plus those the inputs allowed (any finite value)."""
    extra = [c for c in OUTPUT_WHERE_AVAILABLE if c in result and np.isfinite(result[c]).any()]
    return list(OUTPUT_ALWAYS) + extra


def streamed_columns(first: Samples) -> list[str]:
    """The output columns of a file fused chunk by chunk (fusion.chunked): decided by the input's
    columns, since the rows that would give a column its first value are not read yet."""
    has = {
        "alt_m": first.pressure_pa is not None,
        "airspeed_mps": first.pressure_pa is not None and first.diff_pressure_pa is not None,
        "speed_mps": first.gps_speed_mps is not None or first.lat_deg is not None,
    }
    positioned = first.lat_deg is not None and first.lon_deg is not None
    for c in ("east_m", "north_m", "up_m", "course_deg", "distance_m"):
        has[c] = positioned
    return list(OUTPUT_ALWAYS) + [c for c in OUTPUT_WHERE_AVAILABLE if has[c]]


def write_result_csv(
    target: str | Path | io.TextIOBase, result: dict[str, np.ndarray], columns: list[str] | None = None
) -> list[str]:
    """Write rows of `result` (empty cells for NaN); returns the columns written."""
    cols = columns or output_columns(result)
    if isinstance(target, (str, Path)):
        with open(target, "w", newline="", encoding="utf-8") as handle:
            _write(handle, result, cols)
    else:
        _write(target, result, cols)
    return cols


def _write(handle, result, cols) -> None:
    csv.writer(handle, lineterminator="\n").writerow(cols)
    write_result_rows(handle, result, cols)


def write_result_rows(handle, result: dict[str, np.ndarray], cols: list[str]) -> None:
    """The rows of `result` under a header already written (a chunk of a streamed file)."""
    w = csv.writer(handle, lineterminator="\n")
    data = [np.asarray(result[c], dtype=np.float64) for c in cols]
    fmt = ["{:.6f}" if c == "t_s" else "{:.0f}" if c == "segment" else "{:.9g}" for c in cols]
    for i in range(len(data[0]) if data else 0):
        w.writerow(["" if not math.isfinite(v[i]) else f.format(v[i]) for f, v in zip(fmt, data)])
