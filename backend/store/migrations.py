"""Versioned schema migrations, tracked in SQLite's `PRAGMA user_version`.

Each migration runs once, in order, inside one BEGIN IMMEDIATE transaction that re-reads
the version first, so an API server and workers started together never migrate twice.
Append new migrations to MIGRATIONS; never edit one that has shipped.
"""

from __future__ import annotations

import sqlite_utils

from backend.store.db import write_txn
from backend.store.samples import STORED_COLUMNS

_V1 = """
CREATE TABLE boards (
    id INTEGER PRIMARY KEY,
    serial INTEGER NOT NULL UNIQUE,
    name TEXT,
    notes TEXT NOT NULL DEFAULT '',
    calibration_id INTEGER REFERENCES calibrations(id) ON DELETE SET NULL,
    created_at TEXT NOT NULL,
    last_seen_at TEXT
);

CREATE TABLE calibrations (
    id INTEGER PRIMARY KEY,
    board_id INTEGER NOT NULL REFERENCES boards(id) ON DELETE CASCADE,
    version INTEGER NOT NULL,
    calibration TEXT NOT NULL CHECK (json_valid(calibration)),
    note TEXT NOT NULL DEFAULT '',
    created_at TEXT NOT NULL,
    UNIQUE (board_id, version)
);

CREATE TABLE dumps (
    id INTEGER PRIMARY KEY,
    sha256 TEXT NOT NULL UNIQUE CHECK (length(sha256) = 64),
    size_bytes INTEGER NOT NULL CHECK (size_bytes > 0),
    received_at TEXT NOT NULL,
    source TEXT NOT NULL CHECK (source IN ('upload', 'serial')),
    filename TEXT,
    board_id INTEGER REFERENCES boards(id) ON DELETE SET NULL,
    path TEXT NOT NULL,
    parse_report TEXT NOT NULL CHECK (json_valid(parse_report)),
    status TEXT NOT NULL DEFAULT 'queued'
        CHECK (status IN ('queued', 'processing', 'ready', 'failed'))
);
CREATE INDEX dumps_board ON dumps(board_id);

CREATE TABLE rejected_uploads (
    id INTEGER PRIMARY KEY,
    sha256 TEXT NOT NULL UNIQUE,
    size_bytes INTEGER NOT NULL,
    first_received_at TEXT NOT NULL,
    last_received_at TEXT NOT NULL,
    times_received INTEGER NOT NULL DEFAULT 1,
    filename TEXT,
    code TEXT NOT NULL,
    message TEXT NOT NULL,
    path TEXT NOT NULL
);

CREATE TABLE recordings (
    id INTEGER PRIMARY KEY,
    board_id INTEGER NOT NULL REFERENCES boards(id) ON DELETE CASCADE,
    dump_id INTEGER REFERENCES dumps(id) ON DELETE CASCADE,
    source TEXT NOT NULL CHECK (source IN ('dump', 'live')),
    segment_index INTEGER NOT NULL,
    trigger TEXT NOT NULL,
    start_tick INTEGER,
    start_utc_ms INTEGER,
    end_utc_ms INTEGER,
    rate_hz REAL NOT NULL,
    n_samples INTEGER NOT NULL DEFAULT 0,
    duration_s REAL NOT NULL DEFAULT 0,
    status TEXT NOT NULL DEFAULT 'ready' CHECK (status IN ('recording', 'ready')),
    damage TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(damage)),
    summary TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(summary)),
    calibration_id INTEGER REFERENCES calibrations(id) ON DELETE SET NULL,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL
);
CREATE UNIQUE INDEX recordings_dump_segment ON recordings(dump_id, board_id, segment_index, start_tick)
    WHERE dump_id IS NOT NULL;
CREATE INDEX recordings_board_time ON recordings(board_id, start_utc_ms);
CREATE INDEX recordings_time ON recordings(start_utc_ms);

CREATE TABLE samples (
    recording_id INTEGER NOT NULL REFERENCES recordings(id) ON DELETE CASCADE,
    chunk INTEGER NOT NULL,
    first_index INTEGER NOT NULL,
    n INTEGER NOT NULL CHECK (n > 0),
    t_first_s REAL NOT NULL,
    t_last_s REAL NOT NULL,
    PRIMARY KEY (recording_id, chunk)
);

CREATE TABLE jobs (
    id INTEGER PRIMARY KEY,
    kind TEXT NOT NULL CHECK (kind IN ('fuse_dump')),
    dump_id INTEGER NOT NULL REFERENCES dumps(id) ON DELETE CASCADE,
    reason TEXT NOT NULL DEFAULT 'upload',
    state TEXT NOT NULL DEFAULT 'queued' CHECK (state IN ('queued', 'running', 'done', 'failed')),
    stage TEXT NOT NULL DEFAULT 'queued',
    percent REAL NOT NULL DEFAULT 0,
    attempts INTEGER NOT NULL DEFAULT 0,
    lease_owner TEXT,
    lease_expires REAL,
    error TEXT,
    result TEXT CHECK (result IS NULL OR json_valid(result)),
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    updated_at TEXT NOT NULL
);
CREATE INDEX jobs_state ON jobs(state, id);
CREATE INDEX jobs_dump ON jobs(dump_id, id);
"""

# A board measures airspeed only with a pitot fitted; until the admin says so it does not
# (a storage box's differential-pressure noise read as 1.6 m/s of "airspeed").
_V2 = """
ALTER TABLE boards ADD COLUMN measures_airspeed INTEGER NOT NULL DEFAULT 0 CHECK (measures_airspeed IN (0, 1));
"""

# The fusion workers that are running, so that /api/health can say when they are ready (a
# worker imports and compiles fusion before its first claim; a job queued before that waited
# 2-4 s instead of 0.3 s). Each renews `seen_at` every few seconds; a killed one goes stale.
_V3 = """
CREATE TABLE workers (
    id TEXT PRIMARY KEY,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('starting', 'ready', 'waiting')),
    note TEXT,
    started_at TEXT NOT NULL,
    seen_at REAL NOT NULL
);
"""

# The trip of each dump (or live recording) as the transport library detected it after fusion,
# and one row per event with a stable id and its review; a board's event profile (NULL: the
# default, transport.profiles' "standard"). Severities are stored for the board's profile so
# that the fleet's counts need no evaluation; changing the profile re-evaluates them.
_TRIPS_AND_EVENTS = """
ALTER TABLE boards ADD COLUMN transport_profile TEXT;

CREATE TABLE trips (
    id INTEGER PRIMARY KEY,
    dump_id INTEGER UNIQUE REFERENCES dumps(id) ON DELETE CASCADE,
    recording_id INTEGER UNIQUE REFERENCES recordings(id) ON DELETE CASCADE,
    board_id INTEGER NOT NULL REFERENCES boards(id) ON DELETE CASCADE,
    report TEXT CHECK (report IS NULL OR json_valid(report)),
    segments TEXT NOT NULL DEFAULT '[]' CHECK (json_valid(segments)),
    track TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(track)),
    error TEXT,
    profile TEXT NOT NULL,
    verdict TEXT,
    n_high INTEGER NOT NULL DEFAULT 0,
    n_medium INTEGER NOT NULL DEFAULT 0,
    n_low INTEGER NOT NULL DEFAULT 0,
    n_excursions INTEGER NOT NULL DEFAULT 0,
    calibration_id INTEGER REFERENCES calibrations(id) ON DELETE SET NULL,
    detect_ms REAL,
    detected_at TEXT NOT NULL,
    CHECK ((dump_id IS NULL) <> (recording_id IS NULL))
);
CREATE INDEX trips_board ON trips(board_id);

CREATE TABLE events (
    id INTEGER PRIMARY KEY,
    trip_id INTEGER NOT NULL REFERENCES trips(id) ON DELETE CASCADE,
    recording_id INTEGER REFERENCES recordings(id) ON DELETE SET NULL,
    kind TEXT NOT NULL CHECK (kind IN ('shock', 'drop', 'tilt')),
    kind_index INTEGER NOT NULL,
    t_s REAL NOT NULL,
    utc_ms INTEGER,
    t_recording_s REAL,
    quality TEXT NOT NULL,
    severity TEXT NOT NULL CHECK (severity IN ('high', 'medium', 'low')),
    verdict TEXT NOT NULL CHECK (verdict IN ('pass', 'fail', 'undetermined')),
    detail TEXT NOT NULL CHECK (json_valid(detail)),
    reviewed INTEGER NOT NULL DEFAULT 0 CHECK (reviewed IN (0, 1)),
    review_note TEXT NOT NULL DEFAULT '',
    reviewed_by TEXT,
    reviewed_at TEXT,
    created_at TEXT NOT NULL,
    updated_at TEXT NOT NULL,
    UNIQUE (trip_id, kind, kind_index)
);
CREATE INDEX events_trip_time ON events(trip_id, t_s);
CREATE INDEX events_recording_time ON events(recording_id, t_s);
"""

# Accounts (issue 10.1): users with Argon2 hashes, fleets and their members' roles, sign-in
# sessions, API tokens and share links (only SHA-256 digests of their secrets are kept), the
# failed sign-ins that rate limiting counts, and the audit log. Boards and dumps belong to a
# fleet; what existed before accounts joins fleet 1 ("default"). No REFERENCES on the added
# columns: SQLite refuses a non-NULL default on a foreign key added by ALTER TABLE.
_ACCOUNTS = """
CREATE TABLE fleets (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL
);
INSERT INTO fleets (id, name, created_at) VALUES (1, 'default', strftime('%Y-%m-%dT%H:%M:%fZ', 'now'));
ALTER TABLE boards ADD COLUMN fleet_id INTEGER NOT NULL DEFAULT 1;
ALTER TABLE dumps ADD COLUMN fleet_id INTEGER NOT NULL DEFAULT 1;
CREATE INDEX boards_fleet ON boards(fleet_id);
CREATE INDEX dumps_fleet ON dumps(fleet_id);

CREATE TABLE users (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    password_hash TEXT NOT NULL CHECK (password_hash LIKE '$argon2%' OR password_hash = ''),  -- '': no password (one-time links only)
    created_at TEXT NOT NULL,
    password_changed_at TEXT NOT NULL
);

CREATE TABLE fleet_members (
    fleet_id INTEGER NOT NULL REFERENCES fleets(id) ON DELETE CASCADE,
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    role TEXT NOT NULL CHECK (role IN ('viewer', 'operator', 'admin')),
    PRIMARY KEY (fleet_id, user_id)
);

CREATE TABLE sessions (
    secret_sha256 TEXT PRIMARY KEY CHECK (length(secret_sha256) = 64),
    user_id INTEGER NOT NULL REFERENCES users(id) ON DELETE CASCADE,
    created_at TEXT NOT NULL,
    expires_at_s REAL NOT NULL,
    one_time INTEGER NOT NULL DEFAULT 0 CHECK (one_time IN (0, 1))
);
CREATE INDEX sessions_user ON sessions(user_id);

CREATE TABLE api_tokens (
    id INTEGER PRIMARY KEY,
    secret_sha256 TEXT NOT NULL UNIQUE CHECK (length(secret_sha256) = 64),
    name TEXT NOT NULL,
    fleet_id INTEGER NOT NULL REFERENCES fleets(id) ON DELETE CASCADE,
    role TEXT NOT NULL CHECK (role IN ('viewer', 'operator', 'admin')),
    created_by TEXT NOT NULL,
    created_at TEXT NOT NULL,
    last_used_at TEXT,
    revoked_at TEXT
);

CREATE TABLE share_links (
    id INTEGER PRIMARY KEY,
    secret_sha256 TEXT NOT NULL UNIQUE CHECK (length(secret_sha256) = 64),
    kind TEXT NOT NULL CHECK (kind IN ('recording', 'dump')),
    target_id INTEGER NOT NULL,
    fleet_id INTEGER NOT NULL REFERENCES fleets(id) ON DELETE CASCADE,
    created_by TEXT NOT NULL,
    created_at TEXT NOT NULL,
    expires_at_s REAL NOT NULL,
    revoked_at TEXT
);

CREATE TABLE sign_in_failures (
    key TEXT NOT NULL,
    at_s REAL NOT NULL
);
CREATE INDEX sign_in_failures_key ON sign_in_failures(key, at_s);

CREATE TABLE audit_log (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    actor TEXT NOT NULL,
    action TEXT NOT NULL,
    fleet_id INTEGER,
    target TEXT NOT NULL DEFAULT '',
    detail TEXT NOT NULL DEFAULT '{}' CHECK (json_valid(detail))
);
CREATE INDEX audit_log_fleet ON audit_log(fleet_id, id);
"""

# 6: rejected uploads belong to the uploader's fleet (issue 10.1): one row per content and
# fleet, so a fleet's admins see only their own; those from before accounts are fleet 1's.
_REJECTED_BY_FLEET = """
CREATE TABLE rejected_uploads_by_fleet (
    id INTEGER PRIMARY KEY,
    sha256 TEXT NOT NULL,
    fleet_id INTEGER NOT NULL DEFAULT 1 REFERENCES fleets(id) ON DELETE CASCADE,
    size_bytes INTEGER NOT NULL,
    first_received_at TEXT NOT NULL,
    last_received_at TEXT NOT NULL,
    times_received INTEGER NOT NULL DEFAULT 1,
    filename TEXT,
    code TEXT NOT NULL,
    message TEXT NOT NULL,
    path TEXT NOT NULL,
    UNIQUE (sha256, fleet_id)
);
INSERT INTO rejected_uploads_by_fleet (id, sha256, fleet_id, size_bytes, first_received_at, last_received_at,
    times_received, filename, code, message, path)
    SELECT id, sha256, 1, size_bytes, first_received_at, last_received_at, times_received, filename, code, message, path
    FROM rejected_uploads;
DROP TABLE rejected_uploads;
ALTER TABLE rejected_uploads_by_fleet RENAME TO rejected_uploads;
CREATE INDEX rejected_uploads_fleet ON rejected_uploads(fleet_id, last_received_at);
"""

# 7: a dump's own event profile, over its board's (issue 14 section 2: "a board or a dump gets a
# profile"); NULL: the board's.
_DUMP_PROFILE = """
ALTER TABLE dumps ADD COLUMN transport_profile TEXT;
"""

# 8: a fleet's calibration interval (issue 12 section 2: "a per-fleet interval"); NULL: the
# service's calibration_interval_days.
_FLEET_CALIBRATION_INTERVAL = """
ALTER TABLE fleets ADD COLUMN calibration_interval_days REAL;
"""

MIGRATIONS: list[str] = [
    _V1,
    _V2,
    _V3,
    _TRIPS_AND_EVENTS,
    _ACCOUNTS,
    _REJECTED_BY_FLEET,
    _DUMP_PROFILE,
    _FLEET_CALIBRATION_INTERVAL,
]


def _sync_sample_columns(db: sqlite_utils.Database) -> None:
    """One BLOB column per stored column (the fused ones and the records' flags): added when
    fusion/columns.py or samples.RECORD_COLUMNS grows, never dropped."""
    have = {row[1] for row in db.execute("PRAGMA table_info(samples)")}
    for name in STORED_COLUMNS:
        if name not in have:
            db.execute(f'ALTER TABLE samples ADD COLUMN "{name}" BLOB')


def schema_version(db: sqlite_utils.Database) -> int:
    return int(db.execute("PRAGMA user_version").fetchone()[0])


def _refuse_newer(version: int) -> None:
    if version > len(MIGRATIONS):
        raise RuntimeError(
            f"database schema version {version} is newer than this mrec ({len(MIGRATIONS)}): upgrade mrec"
        )


def migrate(db: sqlite_utils.Database) -> int:
    _refuse_newer(schema_version(db))
    if schema_version(db) == len(MIGRATIONS):
        have = {row[1] for row in db.execute("PRAGMA table_info(samples)")}
        if set(STORED_COLUMNS) <= have:
            return schema_version(db)
    with write_txn(db):
        version = schema_version(db)
        _refuse_newer(version)
        for i in range(version, len(MIGRATIONS)):
            for statement in _statements(MIGRATIONS[i]):
                db.execute(statement)
            db.execute(f"PRAGMA user_version={i + 1}")
        _sync_sample_columns(db)
    return schema_version(db)


def _statements(script: str) -> list[str]:
    """executescript() would COMMIT our transaction; run statements one by one instead."""
    import sqlite3

    out, buf = [], ""
    for line in script.splitlines(keepends=True):
        buf += line
        if sqlite3.complete_statement(buf):
            if buf.strip():
                out.append(buf.strip())
            buf = ""
    return out
