"""Fixtures for the live tests: the simulated board on a real pseudo-terminal, settings for
the real app on a real uvicorn server on 127.0.0.1 (tests/conftest.py's `server`), and a
WebSocket client on its live socket."""

from __future__ import annotations

import pytest
from live_testkit import BOARD_SERIAL, WsCollector

from backend.settings import load_settings
from simulator.board import SimulatedBoard
from simulator.pty_board import PtyBoard


@pytest.fixture(scope="session")
def simulated_board():
    """The car figure-eight board, driving while live (so GPS fixes and a track arrive);
    its flash image (a shortened scenario) is computed once for the whole session."""
    return SimulatedBoard("car-figure8", seed=3, board_serial=BOARD_SERIAL, duration_scale=0.2, live_motion="drive")


@pytest.fixture
def board(simulated_board, tmp_path):
    """That board on a fresh pty; `baud=0`: no wire pacing, so a full flash download takes
    seconds, not minutes. `log` keeps every live record produced, to check the store."""
    b = PtyBoard(simulated_board, link_path=tmp_path / "ttyMREC0", baud=0, register=False, keep_log=True)
    b.start()
    yield b
    b.stop()


@pytest.fixture
def settings(tmp_path, board):
    return load_settings(tmp_path / "data", serial_ports=(board.port_path,))


@pytest.fixture
def ws(server):
    c = WsCollector(server.ws_url + "/api/live/ws", server.ws_headers)
    yield c
    c.close()


@pytest.fixture(scope="session", autouse=True)
def compiled_live_fuser():
    """The live path's compiled code (fusion.live_kernel's conversion, ChunkedFusion's forward
    filter) loaded once, before any live test waits for a record: `make install`'s warm_up
    compiled it into numba's cache (the same call), so this only loads it (0.7 s of CPU). It
    used to compile StreamingFusion's per-sample `filter_step`, which no live session runs and
    warm_up does not compile: 41.9 s of CPU after warm_up, the 100-121 s setup of the first live
    test in the clean-clone CI (tests/fusion/test_stream.py, which tests it, compiles it now)."""
    from backend.usecases.fusion import warm_live

    warm_live()
