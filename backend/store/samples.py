"""The fused series, stored column-wise: one row per chunk of a recording, one BLOB per
fused column holding that chunk's values as a little-endian array.

Why not one row per sample: a 4.5 h dump is 81,000 samples x 31 columns; as rows it
takes seconds to write and tens of milliseconds to read back two columns, while the
dashboard needs a whole recording's two columns in a few milliseconds. Chunks keep
appends cheap for live sessions and let a time window read only the chunks it covers.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import sqlite_utils

from fusion.columns import FUSED_COLUMNS

# What the raw records add to the fused series, stored beside it for every recording (a dump's
# segments and a live session's alike), so that detection from the store sees what it sees in a
# parsed dump: the firmware's record flags (ingest.records.RecordFlag: a sample of the period
# saturated, the record that tripped the trigger). Not fused values: not served as chart fields.
RECORD_COLUMNS: dict[str, str] = {"record_flags": "RecordFlag bits"}
STORED_COLUMNS: dict[str, str] = {**FUSED_COLUMNS, **RECORD_COLUMNS}

# float64 where float32 would lose what matters (time, absolute position, long distances).
_WIDE = {"t_s", "utc_ms", "lat_deg", "lon_deg", "east_m", "north_m", "up_m", "distance_m"}
COLUMN_DTYPES: dict[str, np.dtype] = {
    name: np.dtype("<f8") if name in _WIDE else np.dtype("<f4") for name in FUSED_COLUMNS
}
COLUMN_DTYPES["record_flags"] = np.dtype("<f4")  # 16 bits, exact in float32; NaN where not known
CHUNK_SAMPLES = 65_536


class UnknownField(ValueError):
    pass


def _check_fields(fields: Iterable[str]) -> list[str]:
    fields = list(fields)
    unknown = [f for f in fields if f not in STORED_COLUMNS]
    if unknown:
        raise UnknownField(f"unknown field(s): {', '.join(unknown)}; known: {', '.join(STORED_COLUMNS)}")
    return fields


def normalise_columns(columns: Mapping[str, object]) -> tuple[dict[str, np.ndarray], int]:
    """Fusion's output (or a live batch), with the record columns, as 1-D arrays of one common
    length; missing columns become NaN, unknown keys are an error (a misspelt column must not vanish)."""
    unknown = [k for k in columns if k not in STORED_COLUMNS]
    if unknown:
        raise UnknownField(f"not stored columns: {', '.join(unknown)}")
    if "t_s" not in columns:
        raise ValueError("columns must include t_s")
    arrays = {k: np.atleast_1d(np.asarray(v, dtype=np.float64)) for k, v in columns.items()}
    n = arrays["t_s"].shape[0]
    for k, a in arrays.items():
        if a.ndim != 1 or a.shape[0] != n:
            raise ValueError(f"column {k} has shape {a.shape}, expected ({n},)")
    out = {k: arrays.get(k, np.full(n, np.nan)) for k in STORED_COLUMNS}
    return out, n


def next_chunk(db: sqlite_utils.Database, recording_id: int) -> tuple[int, int]:
    row = db.execute(
        "SELECT COALESCE(MAX(chunk) + 1, 0), COALESCE(MAX(first_index + n), 0) FROM samples WHERE recording_id = ?",
        [recording_id],
    ).fetchone()
    return int(row[0]), int(row[1])


def write_chunks(db: sqlite_utils.Database, recording_id: int, columns: dict[str, np.ndarray], n: int) -> int:
    """Append n samples (already normalised) after the recording's last chunk. Caller owns the transaction."""
    if n == 0:
        return 0
    chunk, first = next_chunk(db, recording_id)
    names = list(STORED_COLUMNS)
    sql = (
        "INSERT INTO samples (recording_id, chunk, first_index, n, t_first_s, t_last_s, "
        + ", ".join(f'"{c}"' for c in names)
        + ") VALUES (?, ?, ?, ?, ?, ?, "
        + ", ".join("?" for _ in names)
        + ")"
    )
    t = columns["t_s"]
    for start in range(0, n, CHUNK_SAMPLES):
        stop = min(n, start + CHUNK_SAMPLES)
        blobs = [columns[c][start:stop].astype(COLUMN_DTYPES[c]).tobytes() for c in names]
        db.execute(sql, [recording_id, chunk, first + start, stop - start, float(t[start]), float(t[stop - 1]), *blobs])
        chunk += 1
    return n


def delete_samples(db: sqlite_utils.Database, recording_id: int) -> None:
    db.execute("DELETE FROM samples WHERE recording_id = ?", [recording_id])


def read_series(
    db: sqlite_utils.Database,
    recording_id: int,
    fields: Iterable[str],
    t_min_s: float | None = None,
    t_max_s: float | None = None,
) -> dict[str, np.ndarray]:
    """Columns t_s + fields as float64 arrays, optionally only t_min_s <= t_s <= t_max_s."""
    fields = _check_fields(fields)
    want = list(dict.fromkeys(["t_s", *fields]))
    where, params = "recording_id = ?", [recording_id]
    if t_min_s is not None:
        where += " AND t_last_s >= ?"
        params.append(t_min_s)
    if t_max_s is not None:
        where += " AND t_first_s <= ?"
        params.append(t_max_s)
    rows = db.execute(
        f"SELECT {', '.join(f'{chr(34)}{c}{chr(34)}' for c in want)} FROM samples WHERE {where} ORDER BY chunk",
        params,
    ).fetchall()
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(want):
        parts = []
        for row in rows:
            blob = row[j]
            if blob is None:  # a column added to STORED_COLUMNS after this chunk was written
                n = len(row[0]) // COLUMN_DTYPES["t_s"].itemsize
                parts.append(np.full(n, np.nan))
            else:
                parts.append(np.frombuffer(blob, dtype=COLUMN_DTYPES[name]))
        out[name] = np.concatenate(parts).astype(np.float64) if parts else np.empty(0)
    if t_min_s is not None or t_max_s is not None:
        t = out["t_s"]
        mask = np.ones(t.shape, bool)
        if t_min_s is not None:
            mask &= t >= t_min_s
        if t_max_s is not None:
            mask &= t <= t_max_s
        out = {k: v[mask] for k, v in out.items()}
    return out
