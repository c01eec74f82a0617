"""Download a board's flash into the store: the live session's "Download flash" and
`mrec ingest --serial` both come here, so the image is named and stored the same way."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from backend.permissions import Actor, Resource
from backend.usecases.context import App
from backend.usecases.dumps import IntakeResult, accept_bytes


def flash_file_name(board_serial: int | str, when_s: float | None = None) -> str:
    """board-<serial>-flash-<UTC stamp>.bin: which board, and when its chip was read."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(when_s))
    return f"board-{board_serial}-flash-{stamp}.bin"


def download_board_flash(
    app: App,
    actor: Actor,
    link: Any,
    *,
    board_serial: int,
    progress: Callable[[Any], None] | None = None,
    resume: Any = None,
) -> IntakeResult:
    """Read the whole chip of the board on `link` (an open ingest.serial_link.BoardLink) with
    per-page CRC checks, then accept the image like an upload (source "serial").

    Raises ingest.flash_download.DownloadError when the download stops; its `state`, passed
    back as `resume`, goes on where it stopped. The image is bytes in memory until accepted.
    """
    from ingest.flash_download import download_flash

    app.permissions.require(actor, "board.download_flash", Resource("board", board_serial))
    app.permissions.require(actor, "dump.upload", Resource("dump"))
    image = download_flash(link, progress, state=resume, reconnect_timeout_s=app.settings.flash_reconnect_s)
    return accept_bytes(app, actor, image, filename=flash_file_name(board_serial), source="serial")
