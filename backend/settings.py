"""Where the service keeps its data and how it listens: one place, one precedence order.

Precedence for the data directory: --data-dir, else MREC_DATA_DIR, else a per-user
directory (platformdirs). Everything else has a default here, an MREC_* environment
variable, and an optional `settings.json` in the data directory (written by `mrec demo`
to register the simulated board's port so the dashboard lists it).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import platformdirs

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8000
DEFAULT_MAX_UPLOAD_BYTES = 64 * 1024 * 1024
DEFAULT_LEASE_S = 30.0
DEFAULT_FLASH_RECONNECT_S = 60.0  # a flash download waits this long for its unplugged board
DEFAULT_UPLOAD_IDLE_S = 30.0
DEFAULT_REJECTED_MAX_BYTES = 256 * 1024 * 1024
DEFAULT_REJECTED_MAX_AGE_DAYS = 30.0
SETTINGS_FILE = "settings.json"
# Host names the service always answers for (a browser on this machine); the bound host and the
# configured `allowed_hosts` are added. Any other Host header is refused: DNS rebinding.
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
WILDCARD_BINDS = ("", "0.0.0.0", "::")

_REPO_FRONTEND = Path(__file__).resolve().parent.parent / "frontend"


def default_data_dir() -> Path:
    return Path(platformdirs.user_data_dir("mrec", appauthor=False))


@dataclass(frozen=True)
class Settings:
    data_dir: Path
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    max_upload_bytes: int = DEFAULT_MAX_UPLOAD_BYTES
    lease_s: float = DEFAULT_LEASE_S  # a worker that stops renewing loses its job after this
    max_attempts: int = 3  # claims of one job before it is failed for good (crash loops)
    upload_idle_s: float = DEFAULT_UPLOAD_IDLE_S  # an upload that sends nothing for this long is dropped (408)
    rejected_max_bytes: int = DEFAULT_REJECTED_MAX_BYTES  # rejected/ is pruned, oldest first, to this size
    rejected_max_age_days: float = DEFAULT_REJECTED_MAX_AGE_DAYS  # and of anything older than this
    serial_ports: tuple[str, ...] = ()  # configured ports shown beside the detected ones (and the only URLs allowed)
    allowed_hosts: tuple[str, ...] = ()  # Host names answered beside the loopback names and the bound host
    allowed_origins: tuple[str, ...] = ()  # other origins whose pages may change things ("https://mrec.example")
    session_days: float = 14.0  # a sign-in lasts this long
    secure_cookies: bool = False  # always mark the session cookie Secure (behind a TLS proxy); HTTPS requests always do
    frontend_dir: Path = field(default=_REPO_FRONTEND)
    calibration_interval_days: float = 365.0  # a board's calibration is due this long after it was installed
    flash_reconnect_s: float = DEFAULT_FLASH_RECONNECT_S  # then the download stops, keeping what it read (resumable)

    @property
    def db_path(self) -> Path:
        return self.data_dir / "mrec.db"

    @property
    def dumps_dir(self) -> Path:
        """Raw dumps, content-addressed: dumps/<sha256[:2]>/<sha256>.bin, never modified."""
        return self.data_dir / "dumps"

    @property
    def rejected_dir(self) -> Path:
        """Uploads that are not readable dumps, kept as received for forensics."""
        return self.data_dir / "rejected"

    @property
    def tmp_dir(self) -> Path:
        """Uploads in flight; same filesystem as dumps/ so the final move is an atomic rename."""
        return self.data_dir / "tmp"

    @property
    def trusted_hosts(self) -> tuple[str, ...]:
        """Every host name a request's Host header may name (lower case, no port)."""
        bound = () if self.host in WILDCARD_BINDS else (self.host,)
        names = [h.strip().lower().strip("[]").rstrip(".") for h in LOOPBACK_HOSTS + bound + self.allowed_hosts]
        return tuple(dict.fromkeys(h for h in names if h))

    def ensure_dirs(self) -> None:
        for d in (self.data_dir, self.dumps_dir, self.rejected_dir, self.tmp_dir):
            d.mkdir(parents=True, exist_ok=True)

    def with_serial_port(self, port: str) -> Settings:
        if port in self.serial_ports:
            return self
        return replace(self, serial_ports=self.serial_ports + (port,))

    def save_serial_ports(self) -> None:
        """Persist the configured ports to settings.json so every process of this data dir sees them."""
        path = self.data_dir / SETTINGS_FILE
        current = _read_file(path)
        current["serial_ports"] = list(self.serial_ports)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(current, indent=2) + "\n")
        tmp.replace(path)


def _read_file(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not valid JSON settings ({exc})") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{path}: settings must be a JSON object")
    return data


def _flag(value) -> bool:
    if isinstance(value, bool):
        return value
    if str(value).strip().lower() in ("1", "true", "yes", "on"):
        return True
    if str(value).strip().lower() in ("0", "false", "no", "off", ""):
        return False
    raise ValueError(f"not a yes/no setting: {value!r}")


def load_settings(data_dir: str | os.PathLike | None = None, **overrides) -> Settings:
    """Settings for one process. Keyword overrides (from command-line options) win over
    the environment, which wins over settings.json, which wins over the defaults."""
    env = os.environ
    if data_dir is None:
        data_dir = env.get("MREC_DATA_DIR") or default_data_dir()
    data_dir = Path(data_dir).expanduser().resolve()
    file = _read_file(data_dir / SETTINGS_FILE)

    def pick(key: str, env_key: str, cast, default):
        if overrides.get(key) is not None:
            return cast(overrides[key])
        if env.get(env_key):
            return cast(env[env_key])
        if key in file:
            return cast(file[key])
        return default

    ports_env = env.get("MREC_SERIAL_PORTS")
    ports: list[str] = list(file.get("serial_ports", []))
    if ports_env:
        ports += [p.strip() for p in ports_env.split(",") if p.strip()]  # URLs hold colons: comma-separated
    ports += list(overrides.get("serial_ports") or ())

    def listed(key: str, env_key: str) -> tuple[str, ...]:
        """A list setting: settings.json's, then the environment's (comma-separated), then the options'."""
        values = [str(v) for v in file.get(key, [])]
        values += [v.strip() for v in env.get(env_key, "").split(",") if v.strip()]
        values += list(overrides.get(key) or ())
        return tuple(dict.fromkeys(values))

    return Settings(
        data_dir=data_dir,
        host=pick("host", "MREC_HOST", str, DEFAULT_HOST),
        port=pick("port", "MREC_PORT", int, DEFAULT_PORT),
        max_upload_bytes=pick("max_upload_bytes", "MREC_MAX_UPLOAD_BYTES", int, DEFAULT_MAX_UPLOAD_BYTES),
        lease_s=pick("lease_s", "MREC_LEASE_S", float, DEFAULT_LEASE_S),
        max_attempts=pick("max_attempts", "MREC_MAX_ATTEMPTS", int, 3),
        upload_idle_s=pick("upload_idle_s", "MREC_UPLOAD_IDLE_S", float, DEFAULT_UPLOAD_IDLE_S),
        rejected_max_bytes=pick("rejected_max_bytes", "MREC_REJECTED_MAX_BYTES", int, DEFAULT_REJECTED_MAX_BYTES),
        rejected_max_age_days=pick(
            "rejected_max_age_days", "MREC_REJECTED_MAX_AGE_DAYS", float, DEFAULT_REJECTED_MAX_AGE_DAYS
        ),
        serial_ports=tuple(dict.fromkeys(ports)),
        allowed_hosts=listed("allowed_hosts", "MREC_ALLOWED_HOSTS"),
        allowed_origins=listed("allowed_origins", "MREC_ALLOWED_ORIGINS"),
        session_days=pick("session_days", "MREC_SESSION_DAYS", float, 14.0),
        secure_cookies=pick("secure_cookies", "MREC_SECURE_COOKIES", _flag, False),
        frontend_dir=Path(pick("frontend_dir", "MREC_FRONTEND_DIR", str, str(_REPO_FRONTEND))),
        calibration_interval_days=pick("calibration_interval_days", "MREC_CALIBRATION_INTERVAL_DAYS", float, 365.0),
        flash_reconnect_s=pick("flash_reconnect_s", "MREC_FLASH_RECONNECT_S", float, DEFAULT_FLASH_RECONNECT_S),
    )
