"""Serial ports a board may be on: the system's (serial.tools.list_ports) plus configured ones.

Configured ports come from the caller, from MREC_SERIAL_PORTS (names or pyserial URLs
separated by commas, semicolons or spaces), and from the runtime registry where emulated boards
(`mrec board --pty`) announce their stable port path while they run, so that the dashboard
lists them like plugged-in hardware.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

from serial.tools import list_ports

ENV_PORTS = "MREC_SERIAL_PORTS"
ENV_RUNTIME = "MREC_RUNTIME_DIR"


@dataclass(frozen=True)
class PortInfo:
    device: str  # what BoardLink opens: a device path or a pyserial URL
    description: str = ""
    hwid: str = ""
    vid: int | None = None
    pid: int | None = None
    serial_number: str | None = None
    manufacturer: str | None = None
    source: str = "system"  # "system" | "configured" | "emulated"
    available: bool = True  # the device node exists (always True for URLs)

    def as_dict(self) -> dict:
        return asdict(self)


def runtime_dir() -> Path:
    """Where running emulated boards register themselves (per user)."""
    base = os.environ.get(ENV_RUNTIME) or os.path.join(tempfile.gettempdir(), f"mrec-{os.getuid()}")
    return Path(base) / "ports"


def _is_url(name: str) -> bool:
    return re.match(r"^[a-z][a-z0-9+.-]*://", name) is not None


def _available(name: str) -> bool:
    return _is_url(name) or os.path.exists(name)


def register_port(device: str, description: str, owner_pid: int | None = None) -> Path:
    """Announce an emulated port; returns the registry file (remove it with unregister_port)."""
    d = runtime_dir()
    d.mkdir(parents=True, exist_ok=True)
    entry = d / (re.sub(r"[^A-Za-z0-9_.-]", "_", device.strip("/")) + ".json")
    tmp = entry.with_suffix(".tmp")
    tmp.write_text(json.dumps({"device": device, "description": description, "pid": owner_pid or os.getpid()}))
    os.replace(tmp, entry)
    return entry


def unregister_port(device: str) -> None:
    entry = runtime_dir() / (re.sub(r"[^A-Za-z0-9_.-]", "_", device.strip("/")) + ".json")
    try:
        entry.unlink()
    except FileNotFoundError:
        pass


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _registered() -> list[PortInfo]:
    out = []
    d = runtime_dir()
    if not d.is_dir():
        return out
    for entry in sorted(d.glob("*.json")):
        try:
            info = json.loads(entry.read_text())
            device, pid = str(info["device"]), int(info.get("pid", 0))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if pid and not _pid_alive(pid):
            try:
                entry.unlink()  # left behind by a board that was killed
            except OSError:
                pass
            continue
        out.append(PortInfo(device, str(info.get("description", "")), source="emulated", available=_available(device)))
    return out


def configured_ports(extra: Iterable[str] = ()) -> list[str]:
    names = list(extra)
    env = os.environ.get(ENV_PORTS, "")
    names += [p for p in re.split(r"[,;\s]+", env) if p]  # not ':', which URLs contain
    return names


def list_serial_ports(configured: Iterable[str] = (), include_system: bool = True) -> list[PortInfo]:
    """All candidate ports, de-duplicated by device, system ports first."""
    found: dict[str, PortInfo] = {}
    if include_system:
        for p in sorted(list_ports.comports(), key=lambda p: p.device):
            found[p.device] = PortInfo(
                p.device,
                p.description or "",
                p.hwid or "",
                p.vid,
                p.pid,
                p.serial_number,
                p.manufacturer,
                "system",
                True,
            )
    for info in _registered():
        found.setdefault(info.device, info)
    for name in configured_ports(configured):
        found.setdefault(name, PortInfo(name, "configured", source="configured", available=_available(name)))
    return list(found.values())


def allowed_ports(configured: Iterable[str] = ()) -> set[str]:
    """The ports a live session may open: the system's, the running emulated boards' (device
    paths, never URLs) and the configured ones (the only pyserial URLs allowed: a
    `socket://host:port` typed into the dashboard would make the server connect anywhere)."""
    return {
        p.device
        for p in list_serial_ports(configured)
        if p.source in ("system", "configured") or (p.source == "emulated" and not _is_url(p.device))
    }
