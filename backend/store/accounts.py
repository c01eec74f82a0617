"""Accounts (SQLite): users, fleets and their members, sign-in sessions, API tokens, share
links, failed sign-ins (for rate limiting) and the audit log.

Secrets are never stored: sessions, tokens and share links are looked up by the SHA-256 of
their secret (backend/usecases/accounts.py makes them), and passwords are Argon2 hashes.
"""

from __future__ import annotations

import json
import time

from backend.errors import Conflict, NotFound
from backend.store.db import Repository, ms_to_iso, utc_now_iso

# The fleet each kind of resource belongs to, by the id the use cases name it with.
_FLEET_OF = {
    "board": "SELECT fleet_id FROM boards WHERE serial = ?",
    "dump": "SELECT fleet_id FROM dumps WHERE id = ?",
    "recording": "SELECT b.fleet_id FROM recordings r JOIN boards b ON b.id = r.board_id WHERE r.id = ?",
    "job": "SELECT d.fleet_id FROM jobs j JOIN dumps d ON d.id = j.dump_id WHERE j.id = ?",
    "fleet": "SELECT id FROM fleets WHERE id = ?",
    "event": "SELECT b.fleet_id FROM events e JOIN trips t ON t.id = e.trip_id JOIN boards b ON b.id = t.board_id WHERE e.id = ?",
}


class SqliteAccounts(Repository):
    # --- fleets -------------------------------------------------------------------------

    def fleet_of(self, kind: str, resource_id: int | str) -> int | None:
        """The fleet of a board (by serial), dump, recording, job or fleet; None if there is no
        such resource (or its kind has no fleet)."""
        sql = _FLEET_OF.get(kind)
        if sql is None:
            return None
        try:
            key = int(resource_id)
        except (TypeError, ValueError):
            return None
        if not -(1 << 63) <= key < (1 << 63):
            return None
        row = self._db.execute(sql, [key]).fetchone()
        return None if row is None else int(row[0])

    def create_fleet(self, name: str) -> dict:
        if self.find_fleet(name) is not None:
            raise Conflict(f"a fleet named {name!r} exists already")
        fleet_id = self._db.execute(
            "INSERT INTO fleets (name, created_at) VALUES (?, ?)", [name, utc_now_iso()]
        ).lastrowid
        return self.get_fleet(fleet_id)

    def find_fleet(self, name: str) -> dict | None:
        return next(self._db.query("SELECT * FROM fleets WHERE name = ?", [name]), None)

    def get_fleet(self, fleet_id: int) -> dict:
        row = next(self._db.query("SELECT * FROM fleets WHERE id = ?", [int(fleet_id)]), None)
        if row is None:
            raise NotFound(f"no fleet {fleet_id}")
        return row

    def set_fleet_calibration_interval(self, fleet_id: int, interval_days: float | None) -> dict:
        """The fleet's calibration interval in days (None: the service's default)."""
        self._db.execute(
            "UPDATE fleets SET calibration_interval_days = ? WHERE id = ?",
            [None if interval_days is None else float(interval_days), int(fleet_id)],
        )
        return self.get_fleet(fleet_id)

    def fleets(self, fleet_ids: list[int] | None = None) -> list[dict]:
        """Every fleet (or those in `fleet_ids`) with its numbers of boards and members."""
        sql = (
            "SELECT f.*, (SELECT COUNT(*) FROM boards b WHERE b.fleet_id = f.id) AS n_boards, "
            "(SELECT COUNT(*) FROM fleet_members m WHERE m.fleet_id = f.id) AS n_members FROM fleets f"
        )
        if fleet_ids is None:
            return list(self._db.query(sql + " ORDER BY f.id"))
        marks = ", ".join("?" for _ in fleet_ids) or "NULL"
        return list(self._db.query(f"{sql} WHERE f.id IN ({marks}) ORDER BY f.id", list(fleet_ids)))

    def move_board(self, serial: int, fleet_id: int) -> None:
        """The board and its dumps into another fleet."""
        with self._connections.transaction() as db:
            db.execute("UPDATE boards SET fleet_id = ? WHERE serial = ?", [fleet_id, int(serial)])
            db.execute(
                "UPDATE dumps SET fleet_id = ? WHERE board_id = (SELECT id FROM boards WHERE serial = ?)",
                [fleet_id, int(serial)],
            )

    # --- users and members --------------------------------------------------------------

    def add_user(self, name: str, password_hash: str) -> dict:
        if self.find_user(name) is not None:
            raise Conflict(f"a user named {name!r} exists already")
        now = utc_now_iso()
        user_id = self._db.execute(
            "INSERT INTO users (name, password_hash, created_at, password_changed_at) VALUES (?, ?, ?, ?)",
            [name, password_hash, now, now],
        ).lastrowid
        return self.get_user(user_id)

    def find_user(self, name: str) -> dict | None:
        return next(self._db.query("SELECT * FROM users WHERE name = ?", [name]), None)

    def get_user(self, user_id: int) -> dict:
        row = next(self._db.query("SELECT * FROM users WHERE id = ?", [int(user_id)]), None)
        if row is None:
            raise NotFound(f"no user {user_id}")
        return row

    def users(self) -> list[dict]:
        return list(self._db.query("SELECT * FROM users ORDER BY name"))

    def set_password_hash(self, user_id: int, password_hash: str, *, keep_sessions: bool = False) -> None:
        """A new password; every session of the user ends (unless `keep_sessions`: a rehash)."""
        with self._connections.transaction() as db:
            db.execute(
                "UPDATE users SET password_hash = ?, password_changed_at = ? WHERE id = ?",
                [password_hash, utc_now_iso(), user_id],
            )
            if not keep_sessions:
                db.execute("DELETE FROM sessions WHERE user_id = ?", [user_id])

    def remove_user(self, user_id: int) -> None:
        self._db.execute("DELETE FROM users WHERE id = ?", [user_id])

    def set_member(self, fleet_id: int, user_id: int, role: str | None) -> None:
        """The user's role in the fleet; None removes them from it."""
        if role is None:
            self._db.execute("DELETE FROM fleet_members WHERE fleet_id = ? AND user_id = ?", [fleet_id, user_id])
            return
        self._db.execute(
            "INSERT INTO fleet_members (fleet_id, user_id, role) VALUES (?, ?, ?) "
            "ON CONFLICT(fleet_id, user_id) DO UPDATE SET role = excluded.role",
            [fleet_id, user_id, role],
        )

    def roles_of(self, user_id: int) -> dict[int, str]:
        """{fleet id: role} of the user."""
        return {
            r["fleet_id"]: r["role"]
            for r in self._db.query("SELECT fleet_id, role FROM fleet_members WHERE user_id = ?", [user_id])
        }

    def members(self, fleet_id: int) -> list[dict]:
        return list(
            self._db.query(
                "SELECT u.id AS user_id, u.name, m.role FROM fleet_members m JOIN users u ON u.id = m.user_id "
                "WHERE m.fleet_id = ? ORDER BY u.name",
                [fleet_id],
            )
        )

    # --- sessions -----------------------------------------------------------------------

    def add_session(self, secret_sha256: str, user_id: int, lifetime_s: float, *, one_time: bool = False) -> None:
        now = time.time()
        with self._connections.transaction() as db:
            db.execute("DELETE FROM sessions WHERE expires_at_s < ?", [now])
            db.execute(
                "INSERT INTO sessions (secret_sha256, user_id, created_at, expires_at_s, one_time) "
                "VALUES (?, ?, ?, ?, ?)",
                [secret_sha256, user_id, utc_now_iso(), now + lifetime_s, int(one_time)],
            )

    def session_user(self, secret_sha256: str, *, one_time: bool = False) -> dict | None:
        """The user of a live session (a one-time sign-in secret is used up by the lookup, in a
        write transaction; a session's lookup is a plain read, as every request makes one)."""
        sql = (
            "SELECT u.* FROM sessions s JOIN users u ON u.id = s.user_id "
            "WHERE s.secret_sha256 = ? AND s.expires_at_s > ? AND s.one_time = ?"
        )
        params = [secret_sha256, time.time(), int(one_time)]
        if not one_time:
            return next(self._db.query(sql, params), None)
        with self._connections.transaction() as db:
            row = next(db.query(sql, params), None)
            if row is not None:
                db.execute("DELETE FROM sessions WHERE secret_sha256 = ?", [secret_sha256])
        return row

    def end_session(self, secret_sha256: str) -> None:
        self._db.execute("DELETE FROM sessions WHERE secret_sha256 = ?", [secret_sha256])

    # --- failed sign-ins ----------------------------------------------------------------

    def add_sign_in_failure(self, keys: list[str]) -> None:
        now = time.time()
        with self._connections.transaction() as db:
            db.execute("DELETE FROM sign_in_failures WHERE at_s < ?", [now - 86_400])
            for key in keys:
                db.execute("INSERT INTO sign_in_failures (key, at_s) VALUES (?, ?)", [key, now])

    def sign_in_failures(self, key: str, since_s: float) -> list[float]:
        """When `key` (an account or a client address) failed to sign in since then, oldest first."""
        return [
            r["at_s"]
            for r in self._db.query(
                "SELECT at_s FROM sign_in_failures WHERE key = ? AND at_s >= ? ORDER BY at_s", [key, since_s]
            )
        ]

    def clear_sign_in_failures(self, key: str) -> None:
        self._db.execute("DELETE FROM sign_in_failures WHERE key = ?", [key])

    # --- API tokens ---------------------------------------------------------------------

    def add_token(self, secret_sha256: str, name: str, fleet_id: int, role: str, created_by: str) -> dict:
        token_id = self._db.execute(
            "INSERT INTO api_tokens (secret_sha256, name, fleet_id, role, created_by, created_at) "
            "VALUES (?, ?, ?, ?, ?, ?)",
            [secret_sha256, name, fleet_id, role, created_by, utc_now_iso()],
        ).lastrowid
        return self.get_token(token_id)

    def get_token(self, token_id: int) -> dict:
        row = next(self._db.query(f"{_TOKEN} WHERE t.id = ?", [int(token_id)]), None)
        if row is None:
            raise NotFound(f"no API token {token_id}")
        return row

    def tokens(self, fleet_ids: list[int] | None = None) -> list[dict]:
        if fleet_ids is None:
            return list(self._db.query(f"{_TOKEN} ORDER BY t.id"))
        marks = ", ".join("?" for _ in fleet_ids) or "NULL"
        return list(self._db.query(f"{_TOKEN} WHERE t.fleet_id IN ({marks}) ORDER BY t.id", list(fleet_ids)))

    def use_token(self, secret_sha256: str) -> dict | None:
        """The token with this secret if it is not revoked, its last use set to now (written at
        most once a minute, so a busy ingest station does not make every request a write)."""
        row = next(
            self._db.query(f"{_TOKEN} WHERE t.secret_sha256 = ? AND t.revoked_at IS NULL", [secret_sha256]), None
        )
        if row is not None:
            now = utc_now_iso()
            if row["last_used_at"] is None or row["last_used_at"] < ms_to_iso(time.time() * 1000 - 60_000):
                self._db.execute("UPDATE api_tokens SET last_used_at = ? WHERE id = ?", [now, row["id"]])
                row["last_used_at"] = now
        return row

    def revoke_token(self, token_id: int) -> dict:
        self._db.execute(
            "UPDATE api_tokens SET revoked_at = COALESCE(revoked_at, ?) WHERE id = ?", [utc_now_iso(), int(token_id)]
        )
        return self.get_token(token_id)

    # --- share links --------------------------------------------------------------------

    def add_share(
        self, secret_sha256: str, kind: str, target_id: int, fleet_id: int, created_by: str, expires_at_s: float
    ) -> dict:
        share_id = self._db.execute(
            "INSERT INTO share_links (secret_sha256, kind, target_id, fleet_id, created_by, created_at, expires_at_s) "
            "VALUES (?, ?, ?, ?, ?, ?, ?)",
            [secret_sha256, kind, int(target_id), fleet_id, created_by, utc_now_iso(), float(expires_at_s)],
        ).lastrowid
        return self.get_share(share_id)

    def get_share(self, share_id: int) -> dict:
        row = next(self._db.query("SELECT * FROM share_links WHERE id = ?", [int(share_id)]), None)
        if row is None:
            raise NotFound(f"no share link {share_id}")
        return _without_secret(row)

    def shares(self, fleet_ids: list[int] | None = None) -> list[dict]:
        if fleet_ids is None:
            rows = self._db.query("SELECT * FROM share_links ORDER BY id")
        else:
            marks = ", ".join("?" for _ in fleet_ids) or "NULL"
            rows = self._db.query(f"SELECT * FROM share_links WHERE fleet_id IN ({marks}) ORDER BY id", list(fleet_ids))
        return [_without_secret(r) for r in rows]

    def find_share(self, secret_sha256: str) -> dict | None:
        """The share link with this secret if it is neither revoked nor expired."""
        row = next(
            self._db.query(
                "SELECT * FROM share_links WHERE secret_sha256 = ? AND revoked_at IS NULL AND expires_at_s > ?",
                [secret_sha256, time.time()],
            ),
            None,
        )
        return None if row is None else _without_secret(row)

    def revoke_share(self, share_id: int) -> dict:
        self._db.execute(
            "UPDATE share_links SET revoked_at = COALESCE(revoked_at, ?) WHERE id = ?", [utc_now_iso(), int(share_id)]
        )
        return self.get_share(share_id)

    # --- audit log ----------------------------------------------------------------------

    def audit(self, actor: str, action: str, *, fleet_id: int | None, target: str = "", detail: dict | None = None):
        self._db.execute(
            "INSERT INTO audit_log (at, actor, action, fleet_id, target, detail) VALUES (?, ?, ?, ?, ?, ?)",
            [utc_now_iso(), actor, action, fleet_id, target, json.dumps(detail or {})],
        )

    def first_audit(self, action: str, target: str) -> dict | None:
        """The earliest entry of `action` on `target` (who uploaded dump N: the trip report's evidence)."""
        row = next(
            self._db.query(
                "SELECT * FROM audit_log WHERE action = ? AND target = ? ORDER BY id LIMIT 1", [action, target]
            ),
            None,
        )
        return None if row is None else {**row, "detail": json.loads(row["detail"])}

    def audit_entries(self, fleet_ids: list[int] | None = None, limit: int = 200, offset: int = 0) -> list[dict]:
        """Newest first; with `fleet_ids`, the entries of those fleets (and none of no fleet)."""
        where, params = "", []
        if fleet_ids is not None:
            where = f"WHERE fleet_id IN ({', '.join('?' for _ in fleet_ids) or 'NULL'})"
            params = list(fleet_ids)
        rows = self._db.query(
            f"SELECT * FROM audit_log {where} ORDER BY id DESC LIMIT ? OFFSET ?", [*params, limit, offset]
        )
        return [{**r, "detail": json.loads(r["detail"])} for r in rows]


_TOKEN = (
    "SELECT t.id, t.name, t.fleet_id, f.name AS fleet, t.role, t.created_by, t.created_at, t.last_used_at, "
    "t.revoked_at FROM api_tokens t JOIN fleets f ON f.id = t.fleet_id"
)


def _without_secret(row: dict) -> dict:
    row.pop("secret_sha256", None)
    return row
