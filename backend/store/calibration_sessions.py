"""The raw records of each wizard calibration's session, kept so the fit can be redone.

A session is kept as a flash image (the board's own format, one segment: the records in counts
and the GPS fixes as the live link delivered them), so `mrec calibrate FILE` refits it as it
fits any dump. Files are content-addressed, calibration_sessions/<sha256>.bin, written once and
read-only; the calibration names its file in `notes.source.session_file` (relative to the data
directory)."""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from backend.errors import NotFound
from backend.settings import Settings
from backend.store.dumps import adopt_file, content_path

SESSIONS_DIR = "calibration_sessions"


class FileCalibrationSessions:
    def __init__(self, settings: Settings):
        self._settings = settings

    @property
    def _root(self) -> Path:
        return self._settings.data_dir / SESSIONS_DIR

    def keep(self, image: bytes) -> str:
        """Keep a session's flash image; returns its name (relative to the data directory)."""
        sha256 = hashlib.sha256(image).hexdigest()
        target = content_path(self._root, sha256)
        self._settings.tmp_dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self._settings.tmp_dir, suffix=".session")
        with os.fdopen(fd, "wb") as f:
            f.write(image)
            f.flush()
            os.fsync(f.fileno())
        adopt_file(Path(tmp), target)
        return str(target.relative_to(self._settings.data_dir))

    def path(self, name: str) -> Path:
        """The file of a kept session; NotFound for a name outside calibration_sessions/ or gone."""
        root = self._root.resolve()
        path = (self._settings.data_dir / name).resolve()
        if not path.is_relative_to(root) or not path.is_file():
            raise NotFound(f"no kept calibration session {name!r}")
        return path
